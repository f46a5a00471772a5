//! The phase function: a cyclic Catmull-Rom spline over `k` control points.
//!
//! A phase-functioned layer stores `k` weight sets (control points) evenly spaced around the
//! cycle; the weights at phase `p` blend four neighbouring sets. With `t = k p / 2pi`,
//! `w = t mod 1` and `i = floor(t)`, the four sets are `i - 1, i, i + 1, i + 2` (mod `k`) and
//! their coefficients are the Catmull-Rom basis at `w` (the paper's equation 2; its coefficient
//! for the fourth set, `-w^2/2 + w^3/2`, carries the sign the equation implies, not the one the
//! paper prints). The coefficients sum to one at every `w`, and the spline passes through set
//! `i` at `w = 0`, so the weights are continuous around the whole cycle.
//!
//! The trainer mixes its batched layers with these same coefficients: this module is the only
//! place the spline exists.

use phaserl_export::{Interpolation, MAX_TABLE_SAMPLES, Variant};

use crate::{Error, Result};

/// One full cycle, `2pi`.
pub const CYCLE: f32 = core::f32::consts::TAU;

/// The four weight sets that make up the weights at one phase, and how much each contributes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlPoints {
    /// Indices of the four control points, in spline order (`i - 1, i, i + 1, i + 2` mod `k`).
    pub indices: [u16; 4],
    /// Their coefficients; they sum to one.
    pub weights: [f32; 4],
    /// How many leading entries count: 4 for the spline, 1 or 2 for a phase table (the rest
    /// have index 0 and coefficient 0).
    pub used: u8,
}

/// The cyclic spline for a given number of control points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhaseFunction {
    control_points: u16,
}

/// The Catmull-Rom basis at `w` in `[0, 1]`: coefficients of the control points `i - 1`, `i`,
/// `i + 1` and `i + 2`.
pub(crate) fn catmull_rom(w: f32) -> [f32; 4] {
    let w2 = w * w;
    let w3 = w2 * w;
    [
        -0.5 * w + w2 - 0.5 * w3,
        1.0 - 2.5 * w2 + 1.5 * w3,
        0.5 * w + 2.0 * w2 - 1.5 * w3,
        -0.5 * w2 + 0.5 * w3,
    ]
}

impl PhaseFunction {
    /// A spline over `control_points` sets (4 to 64).
    pub fn new(control_points: usize) -> Result<Self> {
        match Variant::functioned(control_points) {
            Ok(Variant::Functioned { control_points }) => Ok(PhaseFunction { control_points }),
            _ => Err(Error::ControlPoints(control_points)),
        }
    }

    /// Number of control points `k`.
    pub fn control_points(&self) -> usize {
        usize::from(self.control_points)
    }

    /// The control points and coefficients at `phase` (radians; any finite value: negative
    /// phases and phases past `2pi` wrap around the cycle).
    pub fn eval(&self, phase: f32) -> Result<ControlPoints> {
        if !phase.is_finite() {
            return Err(Error::NonFinitePhase);
        }
        let k = f32::from(self.control_points);
        // Dividing by the cycle first makes every multiple of 2pi land exactly on a knot.
        let t = cycle_position(phase, k);
        let knot = libm::floorf(t);
        let mut w = t - knot;
        let mut m = libm::fmodf(knot, k);
        if m < 0.0 {
            m += k;
        }
        let k = self.control_points;
        // `m` is a whole number in [0, k); the `min` only keeps the cast in range for the compiler.
        let mut i = (m as u16).min(k - 1);
        if w >= 1.0 {
            // t just below a knot can round up to exactly 1: it is the next knot.
            w = 0.0;
            i = (i + 1) % k;
        }
        Ok(ControlPoints {
            indices: [(i + k - 1) % k, i, (i + 1) % k, (i + 2) % k],
            weights: catmull_rom(w),
            used: 4,
        })
    }
}

/// `(phase / 2pi) * sets`: where `phase` falls among `sets` knots, counted over many cycles.
/// Near `f32::MAX` the product overflows; there (where f32 cannot resolve a cycle anyway) the
/// fractional part of the cycle count is used instead, so the result is always finite.
fn cycle_position(phase: f32, sets: f32) -> f32 {
    let cycles = phase / CYCLE;
    let t = cycles * sets;
    if t.is_finite() {
        t
    } else {
        (cycles - libm::floorf(cycles)) * sets
    }
}

/// A precomputed phase table: `samples` weight sets at the phases `2pi s / samples`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhaseTable {
    samples: u16,
    interpolation: Interpolation,
}

impl PhaseTable {
    /// A table of `samples` sets (2 to 1024).
    pub fn new(samples: usize, interpolation: Interpolation) -> Result<Self> {
        match u16::try_from(samples) {
            Ok(n) if (2..=MAX_TABLE_SAMPLES).contains(&n) => Ok(PhaseTable {
                samples: n,
                interpolation,
            }),
            _ => Err(Error::TableSamples(samples)),
        }
    }

    /// The sample phase of set `s`: `2pi s / samples`, the phase a table's set `s` was taken at.
    pub fn sample_phase(&self, s: usize) -> f32 {
        CYCLE * (s as f32 / f32::from(self.samples))
    }

    /// The sets and coefficients at `phase`: the nearest set, or the two around it.
    pub fn eval(&self, phase: f32) -> Result<ControlPoints> {
        if !phase.is_finite() {
            return Err(Error::NonFinitePhase);
        }
        let n = f32::from(self.samples);
        let t = cycle_position(phase, n);
        let (knot, w) = match self.interpolation {
            Interpolation::Nearest => (libm::floorf(t + 0.5), 0.0),
            Interpolation::Linear => {
                let knot = libm::floorf(t);
                (knot, t - knot)
            }
        };
        let mut m = libm::fmodf(knot, n);
        if m < 0.0 {
            m += n;
        }
        let k = self.samples;
        let (mut i, mut w) = ((m as u16).min(k - 1), w);
        if w >= 1.0 {
            w = 0.0;
            i = (i + 1) % k;
        }
        Ok(match self.interpolation {
            Interpolation::Nearest => ControlPoints {
                indices: [i, 0, 0, 0],
                weights: [1.0, 0.0, 0.0, 0.0],
                used: 1,
            },
            Interpolation::Linear => ControlPoints {
                indices: [i, (i + 1) % k, 0, 0],
                weights: [1.0 - w, w, 0.0, 0.0],
                used: 2,
            },
        })
    }
}

/// How a policy mixes its weight sets at a phase: the spline over control points, or a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PhaseMixer {
    /// The exact Catmull-Rom spline.
    Spline(PhaseFunction),
    /// A precomputed table.
    Table(PhaseTable),
}

impl PhaseMixer {
    /// The mixer a variant needs (`None` for the variants with one weight set).
    pub fn of(variant: Variant) -> Result<Option<Self>> {
        Ok(match variant {
            Variant::Functioned { control_points } => Some(PhaseMixer::Spline(PhaseFunction::new(
                usize::from(control_points),
            )?)),
            Variant::Table {
                samples,
                interpolation,
            } => Some(PhaseMixer::Table(PhaseTable::new(
                usize::from(samples),
                interpolation,
            )?)),
            _ => None,
        })
    }

    /// The sets and coefficients at `phase`.
    pub fn eval(&self, phase: f32) -> Result<ControlPoints> {
        match self {
            PhaseMixer::Spline(s) => s.eval(phase),
            PhaseMixer::Table(t) => t.eval(phase),
        }
    }
}

/// `phase` wrapped into `[0, 2pi)`.
pub(crate) fn wrap(phase: f32) -> Result<f32> {
    if !phase.is_finite() {
        return Err(Error::NonFinitePhase);
    }
    let r = phase - CYCLE * libm::floorf(phase / CYCLE);
    Ok(if (0.0..CYCLE).contains(&r) { r } else { 0.0 })
}

/// The inputs a variant appends to the observation at `phase`: the values and how many of them
/// are used (none for `np` and `phase`, `p / 2pi` for `ip`, `(sin p, cos p)` for `ip-sincos`).
pub fn phase_inputs(variant: Variant, phase: f32) -> Result<([f32; 2], usize)> {
    let p = wrap(phase)?;
    Ok(match variant {
        Variant::NoPhase | Variant::Functioned { .. } | Variant::Table { .. } => ([0.0; 2], 0),
        Variant::InputPhase => ([p / CYCLE, 0.0], 1),
        Variant::InputSinCos => ([libm::sinf(p), libm::cosf(p)], 2),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's equation 2 written out term by term, for scalar control values.
    fn equation_2(b: [f32; 4], w: f32) -> f32 {
        b[1] + w * (0.5 * b[2] - 0.5 * b[0])
            + w * w * (b[0] - 2.5 * b[1] + 2.0 * b[2] - 0.5 * b[3])
            + w * w * w * (1.5 * b[1] - 1.5 * b[2] + 0.5 * b[3] - 0.5 * b[0])
    }

    #[test]
    fn coefficients_match_equation_2_and_sum_to_one() {
        let b = [0.3, -1.2, 2.5, 0.7];
        for i in 0..=1000 {
            let w = i as f32 / 1000.0;
            let c = catmull_rom(w);
            let mixed: f32 = c.iter().zip(b).map(|(c, b)| c * b).sum();
            assert!((mixed - equation_2(b, w)).abs() < 1e-5, "w = {w}");
            assert!((c.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        }
        assert_eq!(catmull_rom(0.0), [0.0, 1.0, 0.0, 0.0]);
    }

    #[test]
    fn knots_select_one_control_point() {
        for k in [4, 5, 8, 64] {
            let pf = PhaseFunction::new(k).unwrap();
            for j in 0..k {
                let cps = pf.eval(CYCLE * j as f32 / k as f32).unwrap();
                let one = cps.indices[cps
                    .weights
                    .iter()
                    .position(|&w| (w - 1.0).abs() < 1e-4)
                    .unwrap()];
                assert_eq!(usize::from(one), j % k, "k = {k}, knot {j}");
            }
            assert_eq!(pf.eval(0.0).unwrap().indices[1], 0);
            assert_eq!(pf.eval(CYCLE).unwrap(), pf.eval(0.0).unwrap());
        }
    }

    #[test]
    fn any_finite_phase_wraps_around_the_cycle() {
        let pf = PhaseFunction::new(5).unwrap();
        for i in 0..200 {
            let p = -10.0 + i as f32 * 0.1;
            let (a, b) = (pf.eval(p).unwrap(), pf.eval(p + CYCLE).unwrap());
            assert_eq!(a.indices, b.indices, "p = {p}");
            for (x, y) in a.weights.iter().zip(b.weights) {
                assert!((x - y).abs() < 1e-4);
            }
            let idx = a.indices;
            assert!(idx.iter().all(|&i| i < 5));
            assert_eq!(idx[2], (idx[1] + 1) % 5);
        }
        for p in [1e30f32, -1e30, f32::MAX, f32::MIN, 3.0e7] {
            let cps = pf.eval(p).unwrap();
            assert!(cps.indices.iter().all(|&i| i < 5));
            assert!(cps.weights.iter().all(|w| w.is_finite()));
        }
    }

    #[test]
    fn non_finite_phases_are_errors() {
        let pf = PhaseFunction::new(4).unwrap();
        for p in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            assert_eq!(pf.eval(p), Err(Error::NonFinitePhase));
            assert_eq!(wrap(p), Err(Error::NonFinitePhase));
        }
        assert_eq!(PhaseFunction::new(3), Err(Error::ControlPoints(3)));
        assert_eq!(PhaseFunction::new(65), Err(Error::ControlPoints(65)));
    }

    #[test]
    fn wrap_stays_in_one_cycle() {
        for p in [-1e9f32, -CYCLE, -1e-9, 0.0, 1.0, CYCLE, 7.0, 1e9] {
            let r = wrap(p).unwrap();
            assert!((0.0..CYCLE).contains(&r), "{p} -> {r}");
        }
        assert_eq!(phase_inputs(Variant::InputPhase, CYCLE + 0.5).unwrap().1, 1);
        assert!((phase_inputs(Variant::InputPhase, CYCLE / 2.0).unwrap().0[0] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn the_largest_phases_still_mix_finitely() {
        // (phase / 2pi) * k overflows f32 near f32::MAX for k > 6; the mix must stay finite.
        let mixers = [
            PhaseMixer::Spline(PhaseFunction::new(64).unwrap()),
            PhaseMixer::Table(PhaseTable::new(1024, Interpolation::Linear).unwrap()),
            PhaseMixer::Table(PhaseTable::new(12, Interpolation::Nearest).unwrap()),
        ];
        for m in mixers {
            for p in [f32::MAX, -f32::MAX, 3.0e38, -1.0e38, 1.0e30] {
                let c = m.eval(p).unwrap();
                let sum: f32 = c.weights.iter().sum();
                assert!(c.weights.iter().all(|w| w.is_finite()), "{m:?} at {p}");
                assert!((sum - 1.0).abs() < 1e-5, "{m:?} at {p}: {sum}");
            }
        }
    }

    #[test]
    fn tables_pick_their_samples() {
        let n = PhaseTable::new(8, Interpolation::Nearest).unwrap();
        let l = PhaseTable::new(8, Interpolation::Linear).unwrap();
        let step = CYCLE / 8.0;
        assert_eq!(n.eval(3.0 * step + 0.4 * step).unwrap().indices[0], 3);
        assert_eq!(n.eval(3.0 * step + 0.6 * step).unwrap().indices[0], 4);
        assert_eq!(n.eval(-0.4 * step).unwrap().indices[0], 0);
        assert_eq!(
            n.eval(7.6 * step).unwrap().indices[0],
            0,
            "wraps to the first sample"
        );
        let c = l.eval(5.25 * step).unwrap();
        assert_eq!((c.indices[0], c.indices[1], c.used), (5, 6, 2));
        assert!((c.weights[1] - 0.25).abs() < 1e-5);
        let c = l.eval(7.5 * step).unwrap();
        assert_eq!(
            (c.indices[0], c.indices[1]),
            (7, 0),
            "the last interval wraps"
        );
        assert!(PhaseTable::new(1, Interpolation::Linear).is_err());
        assert!(PhaseTable::new(1025, Interpolation::Linear).is_err());
    }
}
