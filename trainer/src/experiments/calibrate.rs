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
    /// The rollouts themselves.
    pub stats: EvalStats,
}

/// Runs `episodes` greedy episodes of the f32 policy `bytes` on `spec` (environment seed
/// `seed`) through the runtime and records every layer's input range.
pub fn calibrate(spec: &EnvSpec, bytes: &[u8], episodes: usize, seed: u64) -> Result<Calibration> {
    let policy = Policy::from_bytes(bytes)?;
    if policy.file().integer().is_some() {
        return Err(Error::Usage(
            "calibrate from the f32 policy, not an integer one".into(),
        ));
    }
    let frames = (policy.observation_dim() / GRID_FRAME).max(1);
    let mut env = spec.build(None, seed, frames)?;
    let layers = policy.file().header().layers.len();
    let mut ranges = vec![(f32::INFINITY, f32::NEG_INFINITY); layers];
    let stats = evaluate_probed(&mut env, Some(&policy), episodes, seed, None, |l, input| {
        if let (LayerInput::Values(v), Some(r)) = (input, ranges.get_mut(l)) {
            for &x in v {
                r.0 = r.0.min(x);
                r.1 = r.1.max(x);
            }
        }
    })?;
    Ok(Calibration { ranges, stats })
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

/// The integer mode for `file` from calibrated input `ranges`: every dense layer in integers,
/// GRU layers in f32. Where a layer requantizes into the next, the next layer's scale is raised
/// if needed above `input scale * largest weight scale`, so that every requantization
/// multiplier is below 1 (the format has no left shift).
pub fn integer_mode(file: &PolicyFile<'_>, ranges: &[(f32, f32)]) -> Result<IntegerMode> {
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
