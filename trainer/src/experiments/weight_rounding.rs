//! Choosing an integer export's int8 weights from the calibration inputs: error-feedback
//! rounding (GPTQ) and the bias correction.
//!
//! Both leave the file format alone. They change which int8 value each weight gets and what
//! each int32 bias is, so that an integer layer's outputs on the inputs the policy meets come
//! closer to the f32 layer's than rounding every weight to its nearest step brings them.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::{Mat, Par};
use phaserl_export::layout::{GateLayout, LayerLayout};
use phaserl_export::{IntegerMode, PolicyFile};

use crate::experiments::calibrate::Calibration;
use crate::files::policy_file::reencode_integer;
use crate::{Error, Result};

/// The GPTQ damping: this fraction of the mean diagonal of `H` is added to its diagonal (the
/// paper's default), so that inputs that barely move, or never do, keep `H` invertible.
const DAMPING: f64 = 0.01;

/// An integer dense layer with what calibration saw of its input.
struct IntegerLayer<'a> {
    /// Its weights and biases in the payload (every weight set, row after row).
    arrays: &'a GateLayout,
    /// Inputs per row.
    width: usize,
    /// Every calibration step's input, `width` values a step.
    inputs: &'a [f32],
}

/// The dense layers that `mode` runs in integers, with their calibration inputs.
fn integer_layers<'a>(
    file: &'a PolicyFile<'_>,
    mode: &IntegerMode,
    cal: &'a Calibration,
) -> Result<Vec<IntegerLayer<'a>>> {
    let layers = &file.layout().layers;
    if cal.inputs.len() != layers.len() || mode.inputs.len() != layers.len() {
        return Err(Error::Usage(
            "weight rounding: the calibration does not match the policy's layers".into(),
        ));
    }
    let mut out = Vec::new();
    for ((layer, q), inputs) in layers.iter().zip(&mode.inputs).zip(&cal.inputs) {
        let (LayerLayout::Dense(arrays), Some(_)) = (layer, q) else {
            continue;
        };
        let width = arrays.weights.len() / arrays.bias.len().max(1);
        if width == 0 || inputs.is_empty() || inputs.len() % width != 0 {
            return Err(Error::Usage(format!(
                "weight rounding: {} calibration values for a layer of {width} inputs",
                inputs.len()
            )));
        }
        out.push(IntegerLayer {
            arrays,
            width,
            inputs,
        });
    }
    Ok(out)
}

/// Each entry's mean over the steps of `inputs` (`width` values a step).
fn means(inputs: &[f32], width: usize) -> Vec<f64> {
    let mut sum = vec![0.0f64; width];
    for step in inputs.chunks_exact(width) {
        for (s, &x) in sum.iter_mut().zip(step) {
            *s += f64::from(x);
        }
    }
    let steps = (inputs.len() / width).max(1) as f64;
    sum.iter().map(|s| s / steps).collect()
}

/// `H = X^T X / T` over the `T` steps of `inputs`, damped: what GPTQ weighs each weight's
/// rounding error with (a weight's error costs in proportion to how its input moves, and two
/// weights' errors cancel as far as their inputs move together).
fn hessian(inputs: &[f32], width: usize) -> Mat<f64> {
    let mut h = Mat::<f64>::zeros(width, width);
    let mut x = vec![0.0f64; width];
    for step in inputs.chunks_exact(width) {
        for (x, &v) in x.iter_mut().zip(step) {
            *x = f64::from(v);
        }
        for i in 0..width {
            if x[i] == 0.0 {
                continue;
            }
            for j in 0..=i {
                h[(i, j)] += x[i] * x[j];
            }
        }
    }
    let steps = (inputs.len() / width).max(1) as f64;
    let mean_diag = (0..width).map(|i| h[(i, i)]).sum::<f64>() / (steps * width as f64);
    for i in 0..width {
        for j in 0..=i {
            h[(i, j)] /= steps;
        }
        // An input that never moved: its weights' errors cost nothing, any value does.
        if h[(i, i)] == 0.0 {
            h[(i, i)] = 1.0;
        }
        h[(i, i)] += DAMPING * mean_diag.max(f64::MIN_POSITIVE);
    }
    h
}

/// The lower Cholesky factor of the symmetric positive definite `a` (its lower triangle read),
/// sequentially, so that the same inputs give the same bits; `None` if `a` is not positive
/// definite.
fn cholesky(mut a: Mat<f64>) -> Option<Mat<f64>> {
    let n = a.nrows();
    let mut mem = MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(
        n,
        Par::Seq,
        Default::default(),
    ));
    llt::factor::cholesky_in_place(
        a.as_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .ok()?;
    for j in 0..n {
        for i in 0..j {
            a[(i, j)] = 0.0;
        }
    }
    Some(a)
}

/// `U` upper triangular with `U^T U = H^-1`: GPTQ's form of the inverse, whose row `j` says how
/// the rounding error of input `j`'s weight is taken up by the weights of the inputs after it.
fn inverse_factor(h: Mat<f64>) -> Result<Mat<f64>> {
    let fail = || Error::Usage("weight rounding: the calibration inputs' H is singular".into());
    let n = h.nrows();
    let l = cholesky(h).ok_or_else(fail)?;
    let mut inv = Mat::<f64>::zeros(n, n);
    let mut mem = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, Par::Seq));
    llt::inverse::inverse(inv.as_mut(), l.as_ref(), Par::Seq, MemStack::new(&mut mem));
    let l = cholesky(inv).ok_or_else(fail)?;
    Ok(l.transpose().to_owned())
}

/// The f32 policy `bytes` with every integer layer's weights replaced by the int8 steps GPTQ
/// (Frantar et al. 2023, "GPTQ: Accurate Post-Training Quantization for Generative
/// Pre-trained Transformers") chooses for them, decoded: input by input, each weight is
/// rounded to its nearest step and its error, weighed by `H^-1`, is added to the weights of the
/// row's later inputs, which are rounded in their turn. This minimises the error of the
/// layer's outputs over the calibration inputs, `(Q - W) H (Q - W)^T`, rather than each
/// weight's own.
///
/// The steps are the writer's ([`phaserl_export::output_scale`]: `max |w| / 127` over output
/// `o`'s rows in every set), so the file the writer makes of the result holds exactly these
/// steps. A row group whose largest weight the feedback moved off `+-127` gets it back, so
/// that the writer finds the same `s[o]`. Every weight set of a phase layer is rounded alike,
/// against the inputs of all phases.
pub fn gptq(bytes: &[u8], mode: &IntegerMode, cal: &Calibration) -> Result<Vec<u8>> {
    let file = PolicyFile::parse(bytes)?;
    let mut values: Vec<f32> = file.values().collect();
    for layer in integer_layers(&file, mode, cal)? {
        let n = layer.width;
        let u = inverse_factor(hessian(layer.inputs, n))?;
        let rows = layer.arrays.bias.len();
        // Every weight set's rows, one set after another.
        let sets = file.header().variant.control_points().max(1);
        let outputs = rows / sets;
        let weights = &mut values[layer.arrays.weights.clone()];
        for o in 0..outputs {
            // The rows of output `o` in every set, and their common step.
            let group: Vec<usize> = (o..rows).step_by(outputs).collect();
            let (mut largest, mut at, mut sign) = (0.0f32, 0, 1.0f64);
            for &r in &group {
                for (j, w) in weights[r * n..(r + 1) * n].iter().enumerate() {
                    if w.abs() > largest {
                        (largest, at, sign) = (w.abs(), r * n + j, f64::from(w.signum()));
                    }
                }
            }
            if largest == 0.0 {
                continue;
            }
            let step = f64::from(phaserl_export::output_scale(weights, sets, outputs, o));
            let mut top = 0.0f64;
            for &r in &group {
                let row = &mut weights[r * n..(r + 1) * n];
                let mut w: Vec<f64> = row.iter().map(|&v| f64::from(v)).collect();
                for j in 0..n {
                    let q = (w[j] / step).round().clamp(-127.0, 127.0);
                    let err = (w[j] - q * step) / u[(j, j)];
                    for k in j + 1..n {
                        w[k] -= err * u[(j, k)];
                    }
                    w[j] = q;
                    top = top.max(q.abs());
                }
                for (v, q) in row.iter_mut().zip(&w) {
                    *v = (q * step) as f32;
                }
            }
            if top < 127.0 {
                weights[at] = (sign * 127.0 * step) as f32;
            }
        }
    }
    Ok(phaserl_export::encode_to_vec(file.header(), &values)?)
}

/// `rounded` (the f32 policy `bytes`, its weights perhaps rounded by [`gptq`]) with every
/// integer layer's biases corrected for the mean error its int8 weights make on the
/// calibration inputs (Nagel et al. 2019, "Data-Free Quantization Through Weight Equalization
/// and Bias Correction", section 4.2): with `W` the trained weights, `Q` the ones the integer
/// file stores, decoded, and `m` the mean of the layer's input, `b' = b - (Q - W) m`, in f64,
/// for every weight set alike. Rounding one weight errs by up to half a step either way, but
/// against inputs whose mean is not zero (after a ReLU none is) a row's errors add up to a
/// shift of its output at every step, which the corrected bias takes back.
pub fn correct_biases(
    bytes: &[u8],
    rounded: &[u8],
    mode: &IntegerMode,
    cal: &Calibration,
) -> Result<Vec<u8>> {
    let file = PolicyFile::parse(bytes)?;
    let trained: Vec<f32> = file.values().collect();
    let quantized = reencode_integer(rounded, mode)?;
    let decoded: Vec<f32> = PolicyFile::parse(&quantized)?.values().collect();
    let mut values: Vec<f32> = PolicyFile::parse(rounded)?.values().collect();
    if decoded.len() != trained.len() || values.len() != trained.len() {
        return Err(Error::Usage(
            "bias correction: the integer file's layout differs from the f32 file's".into(),
        ));
    }
    for layer in integer_layers(&file, mode, cal)? {
        let n = layer.width;
        let mean = means(layer.inputs, n);
        let (w0, b0) = (layer.arrays.weights.start, layer.arrays.bias.start);
        for r in 0..layer.arrays.bias.len() {
            let row = w0 + r * n..w0 + (r + 1) * n;
            let shift: f64 = trained[row.clone()]
                .iter()
                .zip(&decoded[row])
                .zip(&mean)
                .map(|((&w, &q), &m)| (f64::from(q) - f64::from(w)) * m)
                .sum();
            values[b0 + r] = (f64::from(trained[b0 + r]) - shift) as f32;
        }
    }
    Ok(phaserl_export::encode_to_vec(file.header(), &values)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::calibrate::integer_mode;
    use crate::experiments::eval::{EvalStats, Interval};
    use crate::files::policy_file::{self, PolicyMeta};
    use crate::nn::Mlp;
    use phaserl_export::{Activation, Head, Provenance, Variant};
    use phaserl_runtime::{Policy, Workspace};
    use rand::{RngExt, SeedableRng};

    /// A phase-functioned 40-6 linear Q layer (4 weight sets) and its integer mode, with the
    /// calibration `inputs` (40 values a step), int16 input in `[0, 2]`.
    fn layer(inputs: Vec<f32>) -> (Vec<u8>, IntegerMode, Calibration) {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(7);
        let variant = Variant::Functioned { control_points: 4 };
        let mlp = Mlp::<f32>::new(variant, &[40, 6], &[Activation::Linear], &mut rng).unwrap();
        let meta = PolicyMeta {
            head: Head::QValues,
            action_bounds: None,
            estimator: None,
            provenance: Provenance {
                environment: "test",
                algorithm: "init",
                seed: 7,
                training_steps: 0,
                trainer_version: "test",
            },
        };
        let bytes = policy_file::encode(&mlp, &meta).unwrap();
        let mode = integer_mode(&PolicyFile::parse(&bytes).unwrap(), &[(0.0, 2.0)], 16).unwrap();
        let cal = Calibration {
            ranges: vec![(0.0, 2.0)],
            inputs: vec![inputs],
            entries: vec![(0.0, 2.0); 40],
            stats: EvalStats {
                episodes: 0,
                steps: Interval::of(&[]),
                ret: Interval::of(&[]),
                phase_occupancy: None,
            },
        };
        (bytes, mode, cal)
    }

    /// The largest difference between two policies' outputs over `inputs` at five phases.
    fn error(a: &[u8], b: &[u8], inputs: &[f32]) -> f32 {
        let [a, b] = [a, b].map(|p| Policy::from_bytes(p).unwrap());
        let mut ws = Workspace::<64>::new();
        let mut err = 0.0f32;
        for x in inputs.chunks_exact(40) {
            for phase in [0.0, 1.0, 2.5, 4.0, 5.5] {
                let want = a.act(&mut ws, x, phase).unwrap().outputs.to_vec();
                let got = b.act(&mut ws, x, phase).unwrap().outputs.to_vec();
                for (w, g) in want.iter().zip(&got) {
                    err = err.max((w - g).abs());
                }
            }
        }
        err
    }

    /// At the calibration inputs' mean, an integer layer with corrected biases gives the f32
    /// layer's outputs up to its input's int16 rounding, at every phase; uncorrected, its int8
    /// weights shift them by `(Q - W) mean` (here some forty times more).
    #[test]
    fn corrected_biases_take_back_the_weights_mean_error() {
        // Positive means, as a ReLU's outputs have.
        let mean: Vec<f32> = (0..40).map(|j| 0.5 + 0.02 * j as f32).collect();
        let (bytes, mode, cal) = layer(mean.repeat(3));
        let corrected = correct_biases(&bytes, &bytes, &mode, &cal).unwrap();
        let plain = reencode_integer(&bytes, &mode).unwrap();
        let fixed = reencode_integer(&corrected, &mode).unwrap();
        let (plain_err, fixed_err) = (error(&bytes, &plain, &mean), error(&bytes, &fixed, &mean));
        assert!(
            fixed_err * 20.0 < plain_err && fixed_err < 1e-4,
            "corrected {fixed_err}, uncorrected {plain_err}"
        );
    }

    /// On inputs that move together (a few factors and a little noise, as a hidden layer's
    /// do), GPTQ's weights err less over those inputs than the nearest steps, and the writer
    /// keeps exactly the steps it chose.
    #[test]
    fn gptq_beats_nearest_rounding_on_correlated_inputs() {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(11);
        let mix: Vec<f32> = (0..3 * 40)
            .map(|_| rng.random_range(-0.4f32..0.4))
            .collect();
        let mut inputs = Vec::new();
        for _ in 0..400 {
            let z: [f32; 3] = std::array::from_fn(|_| rng.random_range(-1.0f32..1.0));
            for j in 0..40 {
                let v = 1.0 + (0..3).map(|f| z[f] * mix[f * 40 + j]).sum::<f32>();
                inputs.push((v + rng.random_range(-0.02f32..0.02)).clamp(0.0, 2.0));
            }
        }
        let (bytes, mode, cal) = layer(inputs.clone());
        let rounded = gptq(&bytes, &mode, &cal).unwrap();
        let nearest = reencode_integer(&bytes, &mode).unwrap();
        let chosen = reencode_integer(&rounded, &mode).unwrap();
        let decoded: Vec<f32> = PolicyFile::parse(&chosen).unwrap().values().collect();
        let gptq_values: Vec<f32> = PolicyFile::parse(&rounded).unwrap().values().collect();
        let w = PolicyFile::parse(&bytes).unwrap().layout().layers[0].clone();
        let LayerLayout::Dense(arrays) = w else {
            unreachable!()
        };
        for i in arrays.weights.clone() {
            let (a, b) = (decoded[i], gptq_values[i]);
            assert!(
                (a - b).abs() <= 1e-6 * b.abs().max(1e-3),
                "weight {i}: {a} {b}"
            );
        }
        let held_out = &inputs[..40 * 50];
        let (near, ours) = (
            error(&bytes, &nearest, held_out),
            error(&bytes, &chosen, held_out),
        );
        assert!(ours < 0.7 * near, "GPTQ {ours}, nearest {near}");
    }
}
