#![doc = include_str!("../README.md")]
#![no_std]
#![deny(unsafe_code)]

#[cfg(not(any(feature = "f32", feature = "f16", feature = "i8")))]
compile_error!("the runtime serves no weights: enable at least one of the features f32, f16, i8");

mod batch;
#[cfg(all(feature = "dsp", target_arch = "arm", target_feature = "dsp"))]
mod dsp;
mod error;
mod estimator;
mod gru;
mod integer;
mod layers;
mod network;
mod phase;
mod policy;
pub mod replay;

pub use error::{Error, Result};
pub use estimator::PhaseEstimator;
pub use gru::RecurrentState;
pub use network::{Buffers, Observation, SliceWorkspace, Workspace};
pub use policy::{Action, Decision, Policy};
pub use replay::replay;

/// The math a device runs that the trainer shares, defined once here: the phase function and
/// its precomputed tables, the phase inputs of the input-phase variants, observation
/// normalisation, the activations, the greedy choice and the actor's action map. The trainer's
/// batched layers call these, so what it trains is what a device computes.
pub mod math {
    pub use crate::layers::activate;
    pub use crate::network::normalise;
    pub use crate::phase::{CYCLE, ControlPoints, PhaseFunction, PhaseTable, phase_inputs};
    pub use crate::policy::{argmax, to_bounds};

    /// The integer layers' rounding steps (format version 5), as `FORMAT.md` writes them down.
    pub mod integer {
        pub use crate::integer::{
            blend, check_dsp, coefficient, divide_by_power_of_two, quantize, quantize_wide,
            requantize,
        };
    }
}

/// What [`Policy::decide_probed`] shows of each layer as the network runs: its input as f32
/// values, or the int8 values an integer layer hands the next.
pub mod probe {
    pub use crate::network::{LayerInput, Quantized};
}

/// The types of the file format ([`phaserl_export`]) that appear in the runtime's own
/// signatures, so that a firmware crate needs no second dependency to name them.
pub mod format {
    pub use phaserl_export::log::Log;
    pub use phaserl_export::{
        Activation, Error, EstimatorSpec, Head, Header, Interpolation, PolicyFile, Variant,
    };
}
