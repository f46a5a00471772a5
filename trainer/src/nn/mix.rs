//! How a batch's phases mix a phase-functioned layer's weight sets: per sample (the spline's
//! four coefficients for each row), or per phase group (rows that share a phase share one
//! blended weight set), and the blending and spreading kernels both use.

use std::ops::Range;

use phaserl_runtime::math::{ControlPoints, PhaseFunction};

use super::Scalar;
use super::simd::vectorized;

/// The spline coefficients of one batch, shared by every layer evaluated at those phases.
/// Computed by the runtime's [`PhaseFunction`], so trainer and device mix identically.
#[derive(Debug, Clone, PartialEq)]
pub enum PhaseMix {
    /// Plain layers: one weight set, no mixing.
    Plain,
    /// Phase-functioned layers mixing each sample's own four control points' outputs.
    Phase {
        /// `k`.
        control_points: usize,
        /// One entry per sample.
        samples: Vec<ControlPoints>,
    },
    /// Phase-functioned layers over a batch whose samples share a few phases (an estimator's
    /// `n`): each group of samples with the same coefficients gets one weight set, the control
    /// point itself on a knot or the four blended once, so a layer costs about one plain GEMM
    /// instead of `k`. The rows of every array a layer sees are in `order`.
    Grouped {
        /// `k`.
        control_points: usize,
        /// `order[i]` is the batch row that sits at row `i`.
        order: Vec<usize>,
        /// Consecutive row ranges, each sharing one set of coefficients.
        groups: Vec<PhaseGroup>,
        /// The coefficients of the groups off a knot, in [`GroupSet::Blend`] order.
        blends: Vec<ControlPoints>,
    },
}

/// Rows of a [`PhaseMix::Grouped`] batch that share their control points and coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseGroup {
    /// The shared control points.
    pub points: ControlPoints,
    /// Where the group's rows sit.
    pub rows: Range<usize>,
    /// The weight set the rows use.
    pub set: GroupSet,
}

/// The weight set of a [`PhaseGroup`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroupSet {
    /// On a knot (one coefficient 1, the others 0): that control point's own set.
    Knot(usize),
    /// Off a knot: the `n`th set the layer blends (the mix's `blends[n]`).
    Blend(usize),
}

/// The control point `points` reduce to, when one coefficient is 1 and the others 0.
fn knot(points: &ControlPoints) -> Option<usize> {
    let used = &points.weights[..usize::from(points.used)];
    match used.iter().position(|&c| c == 1.0) {
        Some(n) if used.iter().filter(|&&c| c == 0.0).count() == used.len() - 1 => {
            Some(usize::from(points.indices[n]))
        }
        _ => None,
    }
}

impl PhaseMix {
    /// The mix for `control_points` sets (1 means plain) at each of `phases`, every sample mixing
    /// its own control points' outputs.
    pub fn new(control_points: usize, phases: &[f32]) -> Result<Self, phaserl_runtime::Error> {
        if control_points == 1 {
            return Ok(PhaseMix::Plain);
        }
        let pf = PhaseFunction::new(control_points)?;
        let samples = phases
            .iter()
            .map(|&p| pf.eval(p))
            .collect::<Result<_, _>>()?;
        Ok(PhaseMix::Phase {
            control_points,
            samples,
        })
    }

    /// [`PhaseMix::Grouped`] when it is the cheaper way: when blending a weight set for every
    /// group off a knot (about four GEMM rows' worth of work each) costs less than the `k - 1`
    /// extra GEMMs of mixing per sample, that is when fewer than a quarter as many groups are
    /// off a knot as there are samples. Otherwise [`PhaseMix::new`]'s mix.
    pub fn grouped(control_points: usize, phases: &[f32]) -> Result<Self, phaserl_runtime::Error> {
        let mix = Self::new(control_points, phases)?;
        let PhaseMix::Phase { samples, .. } = &mix else {
            return Ok(mix);
        };
        // Groups in order of first appearance, rows in batch order within each.
        let mut keys: Vec<ControlPoints> = Vec::new();
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut blended = 0;
        for (row, cps) in samples.iter().enumerate() {
            match keys.iter().position(|k| k == cps) {
                Some(g) => members[g].push(row),
                None => {
                    if knot(cps).is_none() {
                        blended += 1;
                        if 4 * blended >= samples.len() {
                            return Ok(mix);
                        }
                    }
                    keys.push(*cps);
                    members.push(vec![row]);
                }
            }
        }
        let mut order = Vec::with_capacity(samples.len());
        let mut groups = Vec::with_capacity(keys.len());
        let mut blends = Vec::new();
        for (points, rows) in keys.into_iter().zip(members) {
            let start = order.len();
            order.extend(rows);
            let set = match knot(&points) {
                Some(i) => GroupSet::Knot(i),
                None => {
                    blends.push(points);
                    GroupSet::Blend(blends.len() - 1)
                }
            };
            groups.push(PhaseGroup {
                points,
                rows: start..order.len(),
                set,
            });
        }
        Ok(PhaseMix::Grouped {
            control_points,
            order,
            groups,
            blends,
        })
    }

    /// The row permutation of a grouped mix.
    pub fn order(&self) -> Option<&[usize]> {
        match self {
            PhaseMix::Grouped { order, .. } => Some(order),
            _ => None,
        }
    }
}

/// Entries per pass of [`mix_sets`] and [`spread_sets`]: every array's slice of a pass stays in
/// the L1 cache, so each weight set is read from memory once for all the groups.
const MIX_CHUNK: usize = 512;

/// Writes, for each of `points`, its blend of the `k` sets (each `len` long) of `src` into
/// `dst` (`points.len() * len`), summing the four terms in the order the runtime mixes outputs.
pub(super) fn mix_sets<T: Scalar>(src: &[T], len: usize, points: &[ControlPoints], dst: &mut [T]) {
    vectorized(Sets {
        src,
        len,
        points,
        dst,
        spread: false,
    });
}

/// The transpose of [`mix_sets`]: adds each group's gradient (`src`, `points.len() * len`),
/// scaled by its coefficients, into the `k` sets of `dst`, group by group.
pub(super) fn spread_sets<T: Scalar>(
    src: &[T],
    len: usize,
    points: &[ControlPoints],
    dst: &mut [T],
) {
    vectorized(Sets {
        src,
        len,
        points,
        dst,
        spread: true,
    });
}

/// [`mix_sets`] or (`spread`) [`spread_sets`], as one kernel for [`vectorized`].
struct Sets<'a, T> {
    src: &'a [T],
    len: usize,
    points: &'a [ControlPoints],
    dst: &'a mut [T],
    spread: bool,
}

impl<T: Scalar> pulp::WithSimd for Sets<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let Sets {
            src,
            len,
            points,
            dst,
            spread,
        } = self;
        if spread {
            spread_each(src, len, points, dst);
        } else {
            mix_each(src, len, points, dst);
        }
    }
}

#[inline(always)]
fn mix_each<T: Scalar>(src: &[T], len: usize, points: &[ControlPoints], dst: &mut [T]) {
    for start in (0..len).step_by(MIX_CHUNK) {
        let end = (start + MIX_CHUNK).min(len);
        for (g, cps) in points.iter().enumerate() {
            let [c0, c1, c2, c3] = cps.weights.map(T::from_f32);
            let [s0, s1, s2, s3] = cps
                .indices
                .map(|i| &src[usize::from(i) * len + start..usize::from(i) * len + end]);
            let d = &mut dst[g * len + start..g * len + end];
            for ((((d, &a0), &a1), &a2), &a3) in d.iter_mut().zip(s0).zip(s1).zip(s2).zip(s3) {
                *d = ((c0 * a0 + c1 * a1) + c2 * a2) + c3 * a3;
            }
        }
    }
}

#[inline(always)]
fn spread_each<T: Scalar>(src: &[T], len: usize, points: &[ControlPoints], dst: &mut [T]) {
    for start in (0..len).step_by(MIX_CHUNK) {
        let end = (start + MIX_CHUNK).min(len);
        for (g, cps) in points.iter().enumerate() {
            let s = &src[g * len + start..g * len + end];
            for (&i, &c) in cps.indices.iter().zip(&cps.weights) {
                let (i, c) = (usize::from(i), T::from_f32(c));
                let d = &mut dst[i * len + start..i * len + end];
                for (d, &v) in d.iter_mut().zip(s) {
                    *d += c * v;
                }
            }
        }
    }
}
