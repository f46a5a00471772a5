//! Batched networks with backward passes, on faer.
//!
//! A phase-functioned dense layer with `k` control points is `k` dense layers whose outputs are
//! mixed per sample with the runtime's spline coefficients:
//! `Y = sum_n diag(c_n(p)) (X B_{i_n(p)}^T + b_{i_n(p)})`. The `k` weight sets are stacked into one
//! `(k * out) x in` matrix, so the forward pass is one GEMM, and the backward pass two more
//! (`dB = dZ^T X`, `dX = dZ B`) where `dZ` scatters each sample's output gradient into its four
//! blocks. No per-sample weight matrix is ever formed. A plain layer is the case `k = 1`.
//!
//! A batch whose phases repeat (a phase estimator gives `n` of them) can instead be mixed by
//! phase group ([`PhaseMix::grouped`], asked for with [`MlpCache::grouping_phases`]): the rows
//! of each group share one weight set, the control point itself on a knot or the four blended
//! once, so a layer costs about one plain GEMM. DDPG and TD3 mix this way; DQN and DRQN mix per
//! sample.
//!
//! With `Par::Rayon(2)` the independent halves of a pass (the weight- and input-gradient GEMMs
//! of a backward pass, the two halves of a plain layer's outputs or of a phase layer's rows) run
//! side by side on [`pair`]'s helper thread; every GEMM runs on one thread, so the bits do not
//! depend on the thread count. Our own elementwise loops are compiled for AVX2 where the CPU
//! has it (run-time dispatch through pulp), with the same bits as the baseline build.
//!
//! Parameters live in one flat vector per network, in exactly the order of the policy file's
//! payload, so export, Adam and target-network updates are single passes over a slice.

mod activation;
mod adam;
mod dense;
mod gemm;
mod gru;
mod mix;
mod mlp;
pub mod pair;
mod recurrent;
mod scalar;
mod simd;
mod trace;

pub use adam::{Adam, AdamPart, SoftTarget};
pub use dense::{DenseShape, ForwardPass, Gradients};
pub use faer::Par;
pub use gemm::par_from_threads;
/// The benchmark replays traced GEMMs through the layers' own product.
#[cfg(feature = "cli")]
pub(crate) use gemm::{product, rows, rows_mut};
pub use gru::{GruCache, GruShape, SequenceGradients};
pub use mix::{GroupSet, PhaseGroup, PhaseMix};
pub use mlp::{Mlp, MlpCache, ObsNorm};
pub use recurrent::{RecurrentCache, RecurrentNet};
pub use scalar::Scalar;
pub use trace::{GemmShape, record_gemms};
