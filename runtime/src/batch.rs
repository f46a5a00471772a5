//! Many observations through one network at once, each with exactly the bits of one at a time.
//!
//! [`Policy::act`](crate::Policy::act) streams every weight of the network for each
//! observation. A batch of `LANES` observations is laid out transposed instead, input `j` of
//! every observation side by side (`x[j][lane]`), so that one weight multiplies all of them in
//! one vector operation and is read once for all of them.
//!
//! Only which observation sits in which vector lane changes, not the arithmetic of any one of
//! them. Each lane's sum is taken in exactly the order the dense layers document: accumulator
//! `l` of eight takes inputs `l, l + 8, l + 16, ...` in turn (here all eight accumulators of a
//! lane are computed one after another, which changes no sum), the eight combine as
//! `((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))`, and the inputs past the last whole
//! block of eight are added one by one. The bias, the scale of an `i8` row, the phase mix and
//! the activation follow in `act`'s order, with the same IEEE multiplies and adds, never fused.
//! So every lane's outputs are bit for bit what `act` gives its observation, on every target
//! and whatever vector registers the compiler picks.
//!
//! A phase layer needs, per observation, the weight sets its phase selects. A batch computes
//! each set its observations use once per group of outputs, for all lanes, and each lane keeps
//! the sums of its own sets: a spline over four control points uses all four sets at every
//! phase, so nothing is wasted; with more control points or a phase table, observations sorted
//! by [`Policy::weight_sets`](crate::Policy::weight_sets) share their sets.

use phaserl_export::{Activation, WeightEncoding};

use crate::layers::{DenseWeights, Stored, activate, affine, le, mix2, mix4};
use crate::network::{Layer, Network, Observation};
use crate::phase::ControlPoints;
use crate::{Error, Result};

/// Vectors of eight lanes that hold one value of every observation in a pass.
const VECTORS: usize = 2;

/// Observations a batch pass takes: two of AVX's 256-bit registers per value (or four of
/// SSE's or NEON's 128-bit ones).
pub(crate) const LANES: usize = 8 * VECTORS;

/// One value of every observation in a pass.
pub(crate) type Lanes = [f32; LANES];

/// Eight f32 lanes, multiplied and added lane by lane with IEEE single precision, never fused:
/// what the sums compute in. The portable build uses [`wide::f32x8`] (SSE or NEON registers
/// at the baseline target); [`avx::Avx`] uses 256-bit registers. Every implementation gives
/// the same bits, as eight scalars would.
pub(crate) trait Vector: Copy {
    /// All lanes zero.
    fn zero() -> Self;
    /// All lanes `v`.
    fn splat(v: f32) -> Self;
    /// Eight values.
    fn load(v: &[f32; 8]) -> Self;
    /// The eight lanes.
    fn store(self, out: &mut [f32; 8]);
    /// `self + other`, lane by lane.
    fn add(self, other: Self) -> Self;
    /// `self * other`, lane by lane.
    fn mul(self, other: Self) -> Self;
}

impl Vector for wide::f32x8 {
    #[inline(always)]
    fn zero() -> Self {
        wide::f32x8::ZERO
    }
    #[inline(always)]
    fn splat(v: f32) -> Self {
        wide::f32x8::splat(v)
    }
    #[inline(always)]
    fn load(v: &[f32; 8]) -> Self {
        wide::f32x8::from(*v)
    }
    #[inline(always)]
    fn store(self, out: &mut [f32; 8]) {
        *out = self.to_array();
    }
    #[inline(always)]
    fn add(self, other: Self) -> Self {
        self + other
    }
    #[inline(always)]
    fn mul(self, other: Self) -> Self {
        self * other
    }
}

/// AVX's 256-bit registers, for [`Policy::act_many_avx`](crate::Policy::act_many_avx).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
pub(crate) mod avx {
    use core::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_setzero_ps,
        _mm256_storeu_ps,
    };

    /// Eight lanes in one AVX register. Made only inside `act_many_avx`, which runs only
    /// where the CPU has AVX: that is what makes each intrinsic below sound.
    #[derive(Clone, Copy)]
    pub(crate) struct Avx(__m256);

    impl super::Vector for Avx {
        #[inline(always)]
        fn zero() -> Self {
            // SAFETY: AVX is present (see the type).
            Avx(unsafe { _mm256_setzero_ps() })
        }
        #[inline(always)]
        fn splat(v: f32) -> Self {
            // SAFETY: AVX is present (see the type).
            Avx(unsafe { _mm256_set1_ps(v) })
        }
        #[inline(always)]
        fn load(v: &[f32; 8]) -> Self {
            // SAFETY: AVX is present; `v` is eight readable f32 (an unaligned load).
            Avx(unsafe { _mm256_loadu_ps(v.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, out: &mut [f32; 8]) {
            // SAFETY: AVX is present; `out` is eight writable f32 (an unaligned store).
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn add(self, other: Self) -> Self {
            // SAFETY: AVX is present (see the type).
            Avx(unsafe { _mm256_add_ps(self.0, other.0) })
        }
        #[inline(always)]
        fn mul(self, other: Self) -> Self {
            // SAFETY: AVX is present (see the type).
            Avx(unsafe { _mm256_mul_ps(self.0, other.0) })
        }
    }
}

/// One value of every observation in a pass, in registers.
type Regs<V> = [V; VECTORS];

/// Weight rows (layer outputs) one pass over the inputs computes: with two registers per row
/// of sums, ten of AVX's sixteen hold the sums, two the inputs and one a weight; a weight
/// broadcast feeds two multiplies, an input block five. (Five also divides the usual widths.)
const GROUP: usize = 5;

/// Weight sets whose sums a group of outputs keeps for reuse by another control point slot:
/// enough for every set a tile uses with four control points, or two phases apart with eight.
const CACHED_SETS: usize = 8;

/// `a + b`, lane by lane.
#[inline(always)]
fn add<const O: usize, V: Vector>(mut a: [Regs<V>; O], b: [Regs<V>; O]) -> [Regs<V>; O] {
    for (a, b) in a.iter_mut().zip(&b) {
        for (a, b) in a.iter_mut().zip(b) {
            *a = a.add(*b);
        }
    }
    a
}

/// One value of every lane, in registers.
#[inline(always)]
fn load<V: Vector>(x: &Lanes) -> Regs<V> {
    let mut v = [V::zero(); VECTORS];
    for (v, x) in v.iter_mut().zip(x.as_chunks::<8>().0) {
        *v = V::load(x);
    }
    v
}

/// `O` rows of lanes, in registers.
#[inline(always)]
fn regs<const O: usize, V: Vector>(x: &[Lanes; O]) -> [Regs<V>; O] {
    let mut v = [[V::zero(); VECTORS]; O];
    for (v, x) in v.iter_mut().zip(x) {
        *v = load::<V>(x);
    }
    v
}

/// Accumulator `l` of `O` rows' sums for every lane: inputs `l, l + 8, ...` of the whole
/// blocks `x`, in turn, from zero.
#[inline(always)]
fn accumulator<const O: usize, S: Stored, V: Vector>(
    w: &[&[S::Block]; O],
    x: &[[Lanes; 8]],
    l: usize,
) -> [Regs<V>; O] {
    let mut acc = [[V::zero(); VECTORS]; O];
    for (b, x8) in x.iter().enumerate() {
        let x = load::<V>(&x8[l]);
        for (acc, w) in acc.iter_mut().zip(w) {
            let w = V::splat(S::at(&w[b], l));
            for (a, x) in acc.iter_mut().zip(&x) {
                *a = a.add(w.mul(*x));
            }
        }
    }
    acc
}

/// The sums `sum_j w[o][j] x[j][lane]` of `O` weight rows (stored as `S`) with every lane's
/// input, each lane's sum in the documented order. Every row is exactly `S::BYTES x.len()`
/// bytes, as a checked layer cuts them; another length gives a wrong sum, never a panic.
#[inline(always)]
fn sums<const O: usize, S: Stored, V: Vector>(
    rows: [&[u8]; O],
    x: &[Lanes],
    parts: &mut [[Lanes; O]; 8],
) -> [Lanes; O] {
    let (xb, x_tail) = x.as_chunks::<8>();
    let mut wb: [&[S::Block]; O] = [&[]; O];
    for (w, r) in wb.iter_mut().zip(&rows) {
        let b = S::blocks(r);
        *w = b.get(..xb.len()).unwrap_or(&[]);
    }
    // A row short of the input (impossible for a checked file) leaves every accumulator zero.
    let blocks = if wb.iter().all(|w| w.len() == xb.len()) {
        xb
    } else {
        &[]
    };
    // Each accumulator goes to memory as soon as it is done (`black_box` keeps the compiler
    // from holding it in registers, a matter of speed only), so that the next one has every
    // register: kept, the finished ones crowd the running ones out of them. No closures on
    // this path: one that is not inlined compiles for the baseline registers, not the entry
    // point's.
    for (l, part) in parts.iter_mut().enumerate() {
        let a = accumulator::<O, S, V>(&wb, blocks, l);
        for (p, a) in part.iter_mut().zip(&a) {
            for (p, a) in p.as_chunks_mut::<8>().0.iter_mut().zip(a) {
                a.store(p);
            }
        }
        core::hint::black_box(&mut *part);
    }
    let a01 = add(regs::<O, V>(&parts[0]), regs::<O, V>(&parts[1]));
    let a23 = add(regs::<O, V>(&parts[2]), regs::<O, V>(&parts[3]));
    let a45 = add(regs::<O, V>(&parts[4]), regs::<O, V>(&parts[5]));
    let a67 = add(regs::<O, V>(&parts[6]), regs::<O, V>(&parts[7]));
    let mut s = add(add(a01, a23), add(a45, a67));
    let tail = 8 * xb.len();
    for (s, row) in s.iter_mut().zip(&rows) {
        let row_tail = row.get(S::BYTES * tail..).unwrap_or(&[]);
        for (w, x) in row_tail.chunks_exact(S::BYTES).zip(x_tail) {
            let w = V::splat(S::one(w));
            for (s, x) in s.iter_mut().zip(&load::<V>(x)) {
                *s = s.add(w.mul(*x));
            }
        }
    }
    let mut out = [[0.0f32; LANES]; O];
    for (out, s) in out.iter_mut().zip(&s) {
        for (out, s) in out.as_chunks_mut::<8>().0.iter_mut().zip(s) {
            s.store(out);
        }
    }
    out
}

/// One dense layer over weights stored as `S` for every lane: `y[o][lane]` from
/// `x[j][lane]`, with each lane's control points (`None` for a plain layer). Returns whether
/// every lane's pre-activations were finite; `false` also for buffers that do not fit the
/// layer (impossible in a checked network).
#[inline(always)]
fn dense<S: Stored, V: Vector>(
    layer: &DenseWeights<'_>,
    phases: Option<&LanePhases>,
    x: &[Lanes],
    y: &mut [Lanes],
) -> bool {
    if x.len() != layer.inputs || y.len() != layer.outputs {
        return false;
    }
    let mut finite = true;
    let (groups, rest) = y.as_chunks_mut::<GROUP>();
    let mut parts = [[[0.0f32; LANES]; GROUP]; 8];
    for (g, y) in groups.iter_mut().enumerate() {
        let first = GROUP * g;
        if !outputs::<GROUP, S, V>(layer, phases, first, x, y, &mut parts, &mut finite) {
            return false;
        }
    }
    let done = layer.outputs - rest.len();
    let mut parts = [[[0.0f32; LANES]; 1]; 8];
    for (k, y) in rest.iter_mut().enumerate() {
        let y = core::array::from_mut(y);
        if !outputs::<1, S, V>(layer, phases, done + k, x, y, &mut parts, &mut finite) {
            return false;
        }
    }
    finite
}

/// Weight set `s`'s pre-activations `scale * sum + b` (or `sum + b`) of outputs
/// `first..first + O`, for every lane; `None` if the file lacks them.
#[inline(always)]
fn pre_activations<const O: usize, S: Stored, V: Vector>(
    layer: &DenseWeights<'_>,
    s: usize,
    first: usize,
    x: &[Lanes],
    parts: &mut [[Lanes; O]; 8],
) -> Option<[Lanes; O]> {
    let rb = S::BYTES * layer.inputs;
    let set = layer.set(s)?;
    let mut rows: [&[u8]; O] = [&[]; O];
    let mut bias = [0.0f32; O];
    for (k, (row, b)) in rows.iter_mut().zip(&mut bias).enumerate() {
        let o = first + k;
        *row = set.rows.get(o * rb..o * rb + rb)?;
        *b = le(set.bias.get(4 * o..4 * o + 4)?);
    }
    let mut z = sums::<O, S, V>(rows, x, parts);
    for (k, (z, b)) in z.iter_mut().zip(bias).enumerate() {
        let scale = set.scale::<S>(first + k);
        for z in z.iter_mut() {
            *z = affine::<S>(*z, scale, b);
        }
    }
    Some(z)
}

/// Every lane's output from its pre-activation `z`: `layers::output` lane by lane, as two
/// loops (the finiteness check, then the activation with its kind fixed), so that the compiler
/// turns the cheap activations into vector operations. No closures here (see [`sums`]).
#[inline(always)]
fn finish(act: Activation, z: &Lanes, y: &mut Lanes, finite: &mut bool) {
    let mut all = true;
    for &z in z {
        all &= z.is_finite();
    }
    *finite &= all;
    match act {
        Activation::Relu => {
            for (y, &z) in y.iter_mut().zip(z) {
                *y = activate(Activation::Relu, z);
            }
        }
        _ => {
            for (y, &z) in y.iter_mut().zip(z) {
                *y = activate(act, z);
            }
        }
    }
}

/// The phase of every lane, as the phase layers read it.
pub(crate) struct LanePhases {
    /// Each lane's sets and coefficients.
    cps: [ControlPoints; LANES],
    /// `coefficients[q][lane]`: the coefficient of the lane's set in slot `q`.
    coefficients: [Lanes; 4],
    /// Sets that count (the same for every lane: it is fixed by the policy's variant).
    used: usize,
    /// The sets, when every lane uses the same ones (rows sorted by their weight sets).
    shared: Option<[u16; 4]>,
}

impl LanePhases {
    /// From every lane's control points; `None` if lanes differ in how many sets count
    /// (impossible: the variant fixes it).
    fn new(cps: [ControlPoints; LANES]) -> Option<Self> {
        let used = cps[0].used;
        if cps.iter().any(|c| c.used != used) {
            return None;
        }
        let mut coefficients = [[0.0f32; LANES]; 4];
        for (lane, c) in cps.iter().enumerate() {
            for (q, &w) in c.weights.iter().enumerate() {
                coefficients[q][lane] = w;
            }
        }
        let shared = cps
            .iter()
            .all(|c| c.indices == cps[0].indices)
            .then_some(cps[0].indices);
        Some(LanePhases {
            cps,
            coefficients,
            used: usize::from(used).clamp(1, 4),
            shared,
        })
    }
}

/// Outputs `first..first + O` of a layer for every lane (see [`dense`]); `false` if the file
/// lacks a set or row (impossible for a checked file).
#[inline(always)]
fn outputs<const O: usize, S: Stored, V: Vector>(
    layer: &DenseWeights<'_>,
    phases: Option<&LanePhases>,
    first: usize,
    x: &[Lanes],
    y: &mut [Lanes; O],
    parts: &mut [[Lanes; O]; 8],
    finite: &mut bool,
) -> bool {
    let act = layer.activation;
    let Some(ph) = phases else {
        let Some(z) = pre_activations::<O, S, V>(layer, 0, first, x, parts) else {
            return false;
        };
        for (y, z) in y.iter_mut().zip(&z) {
            finish(act, z, y, finite);
        }
        return true;
    };
    // `slots[q][k][lane]`: output `first + k` of the set in slot `q` of the lane's control
    // points.
    let mut slots = [[[0.0f32; LANES]; O]; 4];
    let used = ph.used;
    if let Some(sets) = ph.shared {
        for (slot, &s) in slots.iter_mut().zip(&sets).take(used) {
            let Some(z) = pre_activations::<O, S, V>(layer, usize::from(s), first, x, parts) else {
                return false;
            };
            *slot = z;
        }
    } else if !gather::<O, S, V>(layer, &ph.cps, used, first, x, &mut slots, parts) {
        return false;
    }
    let [c0, c1, c2, c3] = &ph.coefficients;
    for (k, y) in y.iter_mut().enumerate() {
        let [a0, a1, a2, a3] = [&slots[0][k], &slots[1][k], &slots[2][k], &slots[3][k]];
        let mut z = [0.0f32; LANES];
        // The mix in `act`'s order: the one set of a nearest table, two for a linear one,
        // four for the spline.
        match used {
            1 => z = *a0,
            2 => {
                for (r, z) in z.iter_mut().enumerate() {
                    *z = mix2([c0[r], c1[r]], [a0[r], a1[r]]);
                }
            }
            _ => {
                for (r, z) in z.iter_mut().enumerate() {
                    *z = mix4([c0[r], c1[r], c2[r], c3[r]], [a0[r], a1[r], a2[r], a3[r]]);
                }
            }
        }
        finish(act, &z, y, finite);
    }
    true
}

/// The slots of lanes whose sets differ: each set a slot needs computed for all lanes (once,
/// kept for the other slots that use it) and taken by the lanes that use it there.
#[inline(always)]
fn gather<const O: usize, S: Stored, V: Vector>(
    layer: &DenseWeights<'_>,
    cps: &[ControlPoints; LANES],
    used: usize,
    first: usize,
    x: &[Lanes],
    slots: &mut [[Lanes; O]; 4],
    parts: &mut [[Lanes; O]; 8],
) -> bool {
    let mut cache = [(usize::MAX, [[0.0f32; LANES]; O]); CACHED_SETS];
    let mut cached = 0;
    for (q, slot) in slots.iter_mut().enumerate().take(used) {
        let mut filled = [false; LANES];
        for lane in 0..LANES {
            if filled[lane] {
                continue;
            }
            let s = usize::from(cps[lane].indices[q]);
            let sums = match cache[..cached].iter().find(|(c, _)| *c == s) {
                Some((_, z)) => *z,
                None => {
                    let Some(z) = pre_activations::<O, S, V>(layer, s, first, x, parts) else {
                        return false;
                    };
                    if let Some(entry) = cache.get_mut(cached) {
                        *entry = (s, z);
                        cached += 1;
                    }
                    z
                }
            };
            for other in lane..LANES {
                if usize::from(cps[other].indices[q]) == s {
                    filled[other] = true;
                    for (slot, z) in slot.iter_mut().zip(&sums) {
                        slot[other] = z[other];
                    }
                }
            }
        }
    }
    true
}

impl Network<'_> {
    /// Whether [`forward_lanes`](Self::forward_lanes) serves this network: feed-forward, with
    /// float dense layers only (integer and GRU layers go one observation at a time).
    pub(crate) fn batches(&self) -> bool {
        let layers = self.file().header().layers.len();
        self.state_len() == 0 && (0..layers).all(|i| matches!(self.layer(i), Some(Layer::Dense(_))))
    }

    /// The network on up to [`LANES`] observations (`obs`, one `observation_dim` row each, at
    /// `phases`) in `front` and `back` (each `LANES x` the widest layer), returning the width
    /// of the outputs, which end in `front`. Lanes past the observations repeat the first.
    /// Any error, a non-finite pre-activation in any lane included, is returned for the
    /// caller to find the observation it belongs to.
    #[inline(always)]
    pub(crate) fn forward_lanes<V: Vector>(
        &self,
        front: &mut [Lanes],
        back: &mut [Lanes],
        row: &mut [f32],
        obs: &[f32],
        phases: &[f32],
    ) -> Result<usize> {
        let d = self.observation_dim();
        let mut cps = [ControlPoints::default(); LANES];
        let mut width = 0;
        for lane in 0..LANES {
            let r = if lane < phases.len() { lane } else { 0 };
            let (Some(o), Some(&phase)) = (obs.get(r * d..r * d + d), phases.get(r)) else {
                return Err(Error::NonFiniteOutput);
            };
            if let Some(mixer) = &self.phase {
                cps[lane] = mixer.eval(phase)?;
            }
            width = self.stage_input(Observation::Values(o), phase, row)?;
            for (x, &v) in front.iter_mut().zip(&row[..width]) {
                x[lane] = v;
            }
        }
        let phases = match self.phase {
            Some(_) => Some(LanePhases::new(cps).ok_or(Error::NonFiniteOutput)?),
            None => None,
        };
        let phases = phases.as_ref();
        let (mut src, mut dst) = (front, back);
        let mut i = 0;
        while let Some(layer) = self.layer(i) {
            let Layer::Dense(l) = layer else {
                return Err(Error::NonFiniteOutput);
            };
            let (Some(x), Some(y)) = (src.get(..width), dst.get_mut(..l.outputs)) else {
                return Err(Error::NonFiniteOutput);
            };
            let finite = match l.weights.encoding() {
                #[cfg(feature = "f32")]
                WeightEncoding::F32 => dense::<crate::layers::F32, V>(&l, phases, x, y),
                #[cfg(feature = "f16")]
                WeightEncoding::F16 => dense::<crate::layers::F16, V>(&l, phases, x, y),
                #[cfg(feature = "i8")]
                WeightEncoding::I8 => dense::<crate::layers::I8, V>(&l, phases, x, y),
                // Refused when the network is made.
                #[allow(unreachable_patterns)]
                _ => false,
            };
            if !finite {
                return Err(Error::NonFiniteOutput);
            }
            width = l.outputs;
            core::mem::swap(&mut src, &mut dst);
            i += 1;
        }
        // After an odd number of layers the outputs are in `back`: copy them to `front`.
        if i % 2 == 1 {
            dst[..width].copy_from_slice(&src[..width]);
        }
        Ok(width)
    }
}
