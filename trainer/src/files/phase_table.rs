//! Precomputed phase tables (as PFNN's runtime offers): a `phase` policy's spline sampled at
//! `N` phases around the cycle and stored as `N` plain weight sets, which the runtime serves
//! by nearest sample (one set per layer, a plain network's cost) or by linear interpolation
//! between two. The coefficients are the runtime's, at the runtime's sample phases.

use phaserl_export::{Interpolation, PolicyFile, Variant, encode_to_vec_with};

use phaserl_export::layout::{GateLayout, LayerLayout, Layout};
use phaserl_runtime::math::{ControlPoints, PhaseFunction, PhaseTable};

use crate::{Error, Result};

/// One gate's `N` sets from its `k` control sets: each entry of set `s` is the spline at
/// sample phase `s`, mixed in f64 and rounded once.
fn tabulate_gate(
    old: &[f32],
    k: usize,
    from: &GateLayout,
    coefficients: &[ControlPoints],
    out: &mut [f32],
    to: &GateLayout,
) {
    for (old_range, new_range) in [(&from.weights, &to.weights), (&from.bias, &to.bias)] {
        let src = &old[old_range.clone()];
        let set = src.len() / k;
        let dst = &mut out[new_range.clone()];
        for (s, cps) in coefficients.iter().enumerate() {
            for e in 0..set {
                let v: f64 = cps
                    .indices
                    .iter()
                    .zip(cps.weights)
                    .map(|(&i, c)| {
                        f64::from(c)
                            * f64::from(src.get(usize::from(i) * set + e).copied().unwrap_or(0.0))
                    })
                    .sum();
                dst[s * set + e] = v as f32;
            }
        }
    }
}

/// The bytes of `policy` (a `phase` policy) as a table of `samples` sets served by
/// `interpolation`. Normalisation, bounds, estimator, provenance and the weights' encoding carry
/// over (quantized weights are tabulated from their decoded values, then quantized again).
pub fn tabulate(policy: &[u8], samples: usize, interpolation: Interpolation) -> Result<Vec<u8>> {
    let old = PolicyFile::parse(policy)?;
    let Variant::Functioned { control_points } = old.header().variant else {
        return Err(Error::Usage(format!(
            "a phase table is made from a `phase` policy, not `{}`",
            old.header().variant.name()
        )));
    };
    let spline = PhaseFunction::new(usize::from(control_points))?;
    let table = PhaseTable::new(samples, interpolation)?;
    let coefficients = (0..samples)
        .map(|s| spline.eval(table.sample_phase(s)))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let mut header = old.header().clone();
    header.variant = Variant::Table {
        samples: samples as u16,
        interpolation,
    };
    let layout = Layout::of(&header)?;
    let mut payload = vec![0.0f32; layout.len];
    let old_layout = old.layout();
    let values: Vec<f32> = old.values().collect();
    let k = usize::from(control_points);
    for (from, to) in [
        (&old_layout.observation_mean, &layout.observation_mean),
        (&old_layout.observation_std, &layout.observation_std),
        (&old_layout.action_low, &layout.action_low),
        (&old_layout.action_high, &layout.action_high),
    ] {
        if let (Some(from), Some(to)) = (from, to) {
            payload[to.clone()].copy_from_slice(&values[from.clone()]);
        }
    }
    for (from, to) in old_layout.layers.iter().zip(&layout.layers) {
        match (from, to) {
            (LayerLayout::Dense(f), LayerLayout::Dense(t)) => {
                tabulate_gate(&values, k, f, &coefficients, &mut payload, t);
            }
            (
                LayerLayout::Gru { z, r, h },
                LayerLayout::Gru {
                    z: tz,
                    r: tr,
                    h: th,
                },
            ) => {
                for (f, t) in [(z, tz), (r, tr), (h, th)] {
                    tabulate_gate(&values, k, f, &coefficients, &mut payload, t);
                }
            }
            _ => return Err(Error::Mismatch("layer kinds differ".into())),
        }
    }
    Ok(encode_to_vec_with(&header, &payload, old.encoding())?)
}
