//! Calibrating an integer export (format version 5): the ranges of every layer's input that the
//! f32 policy meets on its own greedy rollouts, turned into int8 quantizers.

use phaserl_export::{IntegerMode, LayerSpec, PolicyFile, Quantizer};
use phaserl_runtime::Policy;
use phaserl_runtime::probe::LayerInput;

use crate::experiments::eval::{EvalStats, evaluate_probed};
use crate::experiments::run::{EnvSpec, GRID_FRAME};
use crate::{Error, Result};

/// What calibration measured: per layer, the smallest and largest input value seen.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Per layer, `(min, max)` over every entry of its input at every step.
    pub ranges: Vec<(f32, f32)>,
    /// Per layer, its input at every step, one after another: what
    /// [`weight_rounding`](crate::experiments::weight_rounding) rounds the weights against.
    pub inputs: Vec<Vec<f32>>,
    /// Per entry of the network's input (observation, then phase inputs), `(min, max)`.
    pub entries: Vec<(f32, f32)>,
    /// The rollouts themselves.
    pub stats: EvalStats,
}

/// Runs `episodes` greedy episodes of the f32 policy `bytes` on `spec` (environment seed
/// `seed`) through the runtime and records every layer's input range: for the first layer (and
/// every entry of its input) the smallest and largest value; for the others, the
/// `percentile`-th and `(100 - percentile)`-th percentiles of every value seen (`100`: the
/// smallest and largest), which keeps a few outliers from coarsening every other value's step.
pub fn calibrate(
    spec: &EnvSpec,
    bytes: &[u8],
    episodes: usize,
    seed: u64,
    percentile: f64,
) -> Result<Calibration> {
    if !(50.0..=100.0).contains(&percentile) {
        return Err(Error::Usage(format!(
            "--calibrate-percentile {percentile}: give a percentile from 50 to 100"
        )));
    }
    let policy = Policy::from_bytes(bytes)?;
    if policy.file().integer().is_some() {
        return Err(Error::Usage(
            "calibrate from the f32 policy, not an integer one".into(),
        ));
    }
    let frames = (policy.observation_dim() / GRID_FRAME).max(1);
    let mut env = spec.build(None, seed, frames)?;
    let layers = policy.file().header().layers.len();
    let empty = (f32::INFINITY, f32::NEG_INFINITY);
    let mut ranges = vec![empty; layers];
    let mut entries = vec![empty; policy.file().header().network_inputs()];
    let mut inputs: Vec<Vec<f32>> = vec![Vec::new(); layers];
    let stats = evaluate_probed(&mut env, Some(&policy), episodes, seed, None, |l, input| {
        if let (LayerInput::Values(v), Some(r), Some(seen)) =
            (input, ranges.get_mut(l), inputs.get_mut(l))
        {
            seen.extend_from_slice(v);
            for &x in v {
                r.0 = r.0.min(x);
                r.1 = r.1.max(x);
            }
            if l == 0 {
                for (e, &x) in entries.iter_mut().zip(v) {
                    *e = (e.0.min(x), e.1.max(x));
                }
            }
        }
    })?;
    if percentile < 100.0 {
        for (r, seen) in ranges.iter_mut().zip(&inputs).skip(1) {
            if seen.is_empty() {
                continue;
            }
            let mut values = seen.clone();
            values.sort_by(f32::total_cmp);
            let at = |q: f64| values[((q / 100.0) * (values.len() - 1) as f64).round() as usize];
            *r = (at(100.0 - percentile), at(percentile));
        }
    }
    Ok(Calibration {
        ranges,
        inputs,
        entries,
        stats,
    })
}

/// The f32 policy `bytes` with its observation normalisation rewritten so that every observation
/// entry spans `[-1, 1]` over the calibration rollouts, and the first layer's weights and biases
/// rescaled to compute the same function: `x' = (x - c) / h` with `c` and `h` the centre and
/// half-width of entry `i`'s range, `W' = W diag(h)` and `b' = b + W c` (in f64, each set of a
/// phase layer alike; an entry that never moved keeps `h = 1`). Returns the new bytes, and
/// rewrites `cal`'s first-layer range and inputs in the new input's units.
///
/// One int8 scale then serves all entries of the first layer's input, where a raw observation
/// would spend it on its widest entry (Hopper's velocities reach +-10 while its angles stay
/// within +-1). The normalisation stays f32, as the file format's always is.
pub fn balance_inputs(bytes: &[u8], cal: &mut Calibration) -> Result<Vec<u8>> {
    let entries = &cal.entries;
    use phaserl_export::layout::{LayerLayout, Layout};
    let file = PolicyFile::parse(bytes)?;
    let h = file.header();
    let d = h.observation_dim as usize;
    let inputs = h.network_inputs();
    if entries.len() != inputs {
        return Err(Error::Usage("calibration saw no step".into()));
    }
    let values: Vec<f32> = file.values().collect();
    let old = file.layout();
    let array = |r: &Option<std::ops::Range<usize>>| r.as_ref().map(|r| values[r.clone()].to_vec());
    let (mean, std) = match (array(&old.observation_mean), array(&old.observation_std)) {
        (Some(m), Some(s)) => (m, s),
        _ => (vec![0.0; d], vec![1.0; d]),
    };
    // Entry i's centre and half-width, in the units of the current normalised input.
    let (centre, half): (Vec<f64>, Vec<f64>) = entries[..d]
        .iter()
        .map(|&(lo, hi)| {
            let (lo, hi) = (f64::from(lo), f64::from(hi));
            let half = (hi - lo) / 2.0;
            if half > 0.0 && half.is_finite() {
                ((hi + lo) / 2.0, half)
            } else {
                (lo, 1.0)
            }
        })
        .unzip();
    let mut header = h.clone();
    header.observation_norm = true;
    let new = Layout::of(&header)?;
    let mut payload = vec![0.0f32; new.len];
    let (Some(m), Some(s)) = (&new.observation_mean, &new.observation_std) else {
        return Err(Error::Usage(
            "no normalisation in the rewritten layout".into(),
        ));
    };
    for i in 0..d {
        let (mu, sigma) = (f64::from(mean[i]), f64::from(std[i]));
        payload[m.start + i] = (mu + sigma * centre[i]) as f32;
        payload[s.start + i] = (sigma * half[i]) as f32;
    }
    for (new_r, old_r) in [
        (&new.action_low, &old.action_low),
        (&new.action_high, &old.action_high),
    ] {
        if let (Some(n), Some(o)) = (new_r, old_r) {
            payload[n.clone()].copy_from_slice(&values[o.clone()]);
        }
    }
    for (l, (nl, ol)) in new.layers.iter().zip(&old.layers).enumerate() {
        for (ng, og) in nl.gates().zip(ol.gates()) {
            payload[ng.weights.clone()].copy_from_slice(&values[og.weights.clone()]);
            payload[ng.bias.clone()].copy_from_slice(&values[og.bias.clone()]);
            let (LayerLayout::Dense(_), 0) = (nl, l) else {
                continue;
            };
            // Fold the new normalisation into the first layer: every set, every output row.
            let rows = ng.bias.len();
            for r in 0..rows {
                let row = ng.weights.start + r * inputs..ng.weights.start + (r + 1) * inputs;
                let mut bias = f64::from(payload[ng.bias.start + r]);
                for (i, w) in payload[row].iter_mut().enumerate().take(d) {
                    bias += f64::from(*w) * centre[i];
                    *w = (f64::from(*w) * half[i]) as f32;
                }
                payload[ng.bias.start + r] = bias as f32;
            }
        }
    }
    if !matches!(new.layers.first(), Some(LayerLayout::Dense(_))) {
        return Err(Error::Usage(
            "the first layer is a GRU: its inputs keep f32 activations".into(),
        ));
    }
    let rest = entries[d..]
        .iter()
        .fold((-1.0f32, 1.0f32), |(lo, hi), &(a, b)| {
            (lo.min(a), hi.max(b))
        });
    if let Some(r) = cal.ranges.first_mut() {
        *r = rest;
    }
    if let Some(seen) = cal.inputs.first_mut() {
        for step in seen.chunks_exact_mut(inputs) {
            for ((x, c), h) in step.iter_mut().zip(&centre).zip(&half) {
                *x = ((f64::from(*x) - c) / h) as f32;
            }
        }
    }
    Ok(phaserl_export::encode_to_vec(&header, &payload)?)
}

/// The int8 quantizer of values in `[lo, hi]`, TFLite's choice: the range widened to hold 0,
/// `scale = (hi - lo) / 255`, and the zero point `round(-128 - lo / scale)`, so that 0 is
/// exactly representable.
pub fn quantizer(lo: f32, hi: f32) -> Quantizer {
    let (lo, hi) = (lo.min(0.0), hi.max(0.0));
    let scale = (hi - lo) / 255.0;
    let scale = if scale > 0.0 && scale.is_finite() {
        scale
    } else {
        1.0 / 255.0
    };
    with_scale(lo, scale)
}

/// The quantizer with `scale` whose zero point puts `lo` (at most 0) at -128.
fn with_scale(lo: f32, scale: f32) -> Quantizer {
    let zero = (-128.0 - lo.min(0.0) / scale).round().clamp(-128.0, 127.0);
    Quantizer {
        scale,
        zero_point: zero as i8,
    }
}

/// How far past its calibrated range a 16-bit network input still quantizes without clipping:
/// four times it. Observations off the calibration rollouts reach past their extremes (Hopper's
/// velocities do), and a clipped input entry errs by all of its excess, where the headroom costs
/// two of the int16 step's fifteen bits, still far finer than the int8 layers after it. (An
/// 8-bit input keeps its calibrated range, as TFLite's does: there two bits are too dear.)
const INPUT_HEADROOM: f32 = 4.0;

/// The integer mode for `file` from calibrated input `ranges`: every dense layer in integers,
/// GRU layers in f32. Where a layer requantizes into the next, the next layer's scale is raised
/// if needed above `input scale * largest weight scale`, so that every requantization
/// multiplier is below 1 (the format has no left shift). With `input_bits` 16, the layers that
/// read f32 values (the first, or one after a GRU) quantize them to symmetric int16:
/// `scale = INPUT_HEADROOM max(|lo|, |hi|) / 32767`, zero point 0.
pub fn integer_mode(
    file: &PolicyFile<'_>,
    ranges: &[(f32, f32)],
    input_bits: u8,
) -> Result<IntegerMode> {
    let layers = &file.header().layers;
    if ranges.len() != layers.len() || ranges.iter().any(|(lo, hi)| lo > hi) {
        return Err(Error::Usage(
            "calibration saw no step: give --calibrate-episodes at least 1".into(),
        ));
    }
    let mut inputs: Vec<Option<Quantizer>> = layers
        .iter()
        .zip(ranges)
        .map(|(l, &(lo, hi))| matches!(l, LayerSpec::Dense(_)).then(|| quantizer(lo, hi)))
        .collect();
    if input_bits == 16 {
        for l in 0..layers.len() {
            let from_f32 = l == 0 || inputs[l - 1].is_none();
            if let (true, Some(q)) = (from_f32, &mut inputs[l]) {
                let (lo, hi) = ranges[l];
                let largest = lo.abs().max(hi.abs());
                *q = Quantizer {
                    scale: if largest > 0.0 {
                        INPUT_HEADROOM * largest / 32767.0
                    } else {
                        1.0 / 32767.0
                    },
                    zero_point: 0,
                };
            }
        }
    }
    let largest = largest_weight_scales(file);
    for l in 0..layers.len().saturating_sub(1) {
        if let (Some(this), Some(next)) = (inputs[l], inputs[l + 1]) {
            let floor = this.scale * largest[l] * (1.0 + 1.0 / 65536.0);
            if next.scale <= floor {
                inputs[l + 1] = Some(with_scale(ranges[l + 1].0, floor));
            }
        }
    }
    let mut mode = IntegerMode {
        inputs: heapless::Vec::new(),
        input_bits,
    };
    for q in inputs {
        mode.inputs
            .push(q)
            .map_err(|_| Error::Usage("too many layers".into()))?;
    }
    Ok(mode)
}

/// Per layer, the largest weight magnitude over 127 (1 for a layer of zeros): the largest
/// per-output scale the writer will choose.
fn largest_weight_scales(file: &PolicyFile<'_>) -> Vec<f32> {
    let values: Vec<f32> = file.values().collect();
    file.layout()
        .layers
        .iter()
        .map(|layer| {
            let m = layer
                .gates()
                .flat_map(|g| values[g.weights.clone()].iter())
                .fold(0.0f32, |m, w| m.max(w.abs()));
            if m > 0.0 { m / 127.0 } else { 1.0 }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::eval::Interval;

    /// The balanced policy computes the original's outputs (up to f32 rounding) at every phase,
    /// with every observation entry's calibrated range mapped onto [-1, 1].
    #[test]
    fn balancing_keeps_the_function() {
        use crate::files::policy_file::{self, PolicyMeta};
        use crate::nn::Mlp;
        use phaserl_export::{Activation, Head, Provenance, Variant};
        use phaserl_runtime::Workspace;
        use rand::SeedableRng;
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(5);
        let acts = [Activation::Relu, Activation::Tanh];
        let mlp = Mlp::<f32>::new(
            Variant::Functioned { control_points: 4 },
            &[5, 12, 3],
            &acts,
            &mut rng,
        )
        .unwrap();
        let (low, high) = ([-1.0f32; 3], [1.0f32; 3]);
        let meta = PolicyMeta {
            head: Head::Actor,
            action_bounds: Some((&low, &high)),
            estimator: None,
            provenance: Provenance {
                environment: "test",
                algorithm: "init",
                seed: 5,
                training_steps: 0,
                trainer_version: "test",
            },
        };
        let bytes = policy_file::encode(&mlp, &meta).unwrap();
        let entries = [
            (-10.0, 10.0),
            (0.0, 1.0),
            (-0.5, 2.5),
            (3.0, 3.0),
            (-1e-3, 1e-3),
        ];
        let mut cal = Calibration {
            ranges: vec![(-10.0, 10.0); 2],
            // Two steps: entry 1 at its range's centre and at its top, entry 2 half its
            // half-width below its centre.
            inputs: vec![
                vec![0.0, 0.5, 0.25, 3.0, 0.0, 0.0, 1.0, 0.25, 3.0, 0.0],
                vec![],
            ],
            entries: entries.to_vec(),
            stats: EvalStats {
                episodes: 0,
                steps: Interval::of(&[]),
                ret: Interval::of(&[]),
                phase_occupancy: None,
            },
        };
        let balanced = balance_inputs(&bytes, &mut cal).unwrap();
        assert_eq!(cal.ranges[0], (-1.0, 1.0));
        // The calibration inputs move with the entries.
        let x = &cal.inputs[0];
        assert_eq!([x[1], x[2], x[6], x[7]], [0.0, -0.5, 1.0, -0.5]);
        let file = PolicyFile::parse(&balanced).unwrap();
        assert!(file.header().observation_norm);
        let (a, b) = (
            Policy::from_bytes(&bytes).unwrap(),
            Policy::from_bytes(&balanced).unwrap(),
        );
        let mut ws = Workspace::<16>::new();
        for t in 0..40 {
            let t = t as f32;
            let obs = [
                8.0 * (0.3 * t).sin(),
                0.5 + 0.5 * (0.7 * t).cos(),
                1.0 + 1.5 * (0.2 * t).sin(),
                3.0,
                1e-3 * (1.3 * t).cos(),
            ];
            let phase = 0.37 * t;
            let want = a.act(&mut ws, &obs, phase).unwrap().outputs.to_vec();
            let got = b.act(&mut ws, &obs, phase).unwrap().outputs.to_vec();
            for (w, g) in want.iter().zip(&got) {
                assert!((w - g).abs() < 1e-4, "{t}: {want:?} {got:?}");
            }
            // Inside its calibrated range, every entry is inside [-1, 1] after the new
            // normalisation (the constant entry sits at 0).
            let layout = file.layout();
            let (m, s) = (
                file.array(layout.observation_mean.as_ref().unwrap()),
                file.array(layout.observation_std.as_ref().unwrap()),
            );
            for (i, &x) in obs.iter().enumerate() {
                let v = (x - m.get(i).unwrap()) / s.get(i).unwrap();
                assert!((-1.0001..=1.0001).contains(&v), "entry {i}: {v}");
            }
        }
    }

    #[test]
    fn zero_is_exact() {
        let q = quantizer(0.0, 5.1);
        assert_eq!(q.zero_point, -128);
        assert!((q.scale - 0.02).abs() < 1e-7);
        // -128 + 127.5 = -0.5, rounded away from zero.
        let q = quantizer(-1.0, 1.0);
        assert_eq!(q.zero_point, -1);
        let q = quantizer(-3.0, 1.0);
        // 0 maps to -128 + 3/4 * 255 = 63.25 -> 63.
        assert_eq!(q.zero_point, 63);
        assert_eq!(quantizer(0.0, 0.0).scale, 1.0 / 255.0);
    }
}
