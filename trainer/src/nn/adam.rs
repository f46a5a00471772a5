//! Adam (Kingma and Ba 2014) over a flat parameter slice.

use super::Scalar;

/// Adam's state for one parameter vector.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Adam<T> {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator guard.
    pub eps: f64,
    /// Keeps every value the step computes out of the subnormal range, where x86 arithmetic
    /// takes a microcode assist about a hundred times slower than a normal operation:
    /// gradients below `1e-15` in magnitude count as zero (so `g^2` stays normal) and moments
    /// below `1e-30` are set to zero (so their decay does too). A parameter whose gradient stays
    /// zero (a dead ReLU's) otherwise has its first moment decay by `beta1` every step into
    /// that range: in DDPG's 250,000-parameter networks that made Adam slower than the GEMMs.
    /// Off unless asked for, so DQN's and DRQN's runs keep their bits (and their checkpoints
    /// their layout).
    #[serde(skip)]
    pub flush_subnormals: bool,
    m: Vec<T>,
    v: Vec<T>,
    t: u64,
}

impl<T: Scalar> Adam<T> {
    /// Adam with the usual defaults (0.9, 0.999, 1e-8) for `len` parameters.
    pub fn new(len: usize, lr: f64) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            flush_subnormals: false,
            m: vec![T::from_f32(0.0); len],
            v: vec![T::from_f32(0.0); len],
            t: 0,
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One update of `params` along `-grads`, bias-corrected as in the paper. Elementwise, so
    /// splitting it over two threads (`threads > 1`) gives the same bits as one.
    pub fn step(&mut self, params: &mut [T], grads: &[T], threads: usize) {
        self.t += 1;
        let t = self.t as i32;
        let c = AdamStep {
            b1: T::from_f64(self.beta1),
            b2: T::from_f64(self.beta2),
            one_b1: T::from_f64(1.0 - self.beta1),
            one_b2: T::from_f64(1.0 - self.beta2),
            step: T::from_f64(self.lr / (1.0 - self.beta1.powi(t))),
            v_scale: T::from_f64(1.0 / (1.0 - self.beta2.powi(t))),
            eps: T::from_f64(self.eps),
            flush: self.flush_subnormals,
        };
        if threads <= 1 {
            c.apply(params, grads, &mut self.m, &mut self.v);
            return;
        }
        // Two halves, the second on `pair`'s helper when there is one.
        let half = params.len() / 2;
        let (p0, p1) = params.split_at_mut(half);
        let (g0, g1) = grads.split_at(half);
        let (m0, m1) = self.m.split_at_mut(half);
        let (v0, v1) = self.v.split_at_mut(half);
        super::pair::join(|| c.apply(p0, g0, m0, v0), || c.apply(p1, g1, m1, v1));
    }
}

/// The constants of one Adam step.
#[derive(Clone, Copy)]
struct AdamStep<T> {
    b1: T,
    b2: T,
    one_b1: T,
    one_b2: T,
    step: T,
    v_scale: T,
    eps: T,
    flush: bool,
}

impl<T: Scalar> AdamStep<T> {
    // Indexed loops over slices cut to one length: LLVM vectorises these (it left the zipped
    // iterators scalar, sqrt and division one float at a time).
    fn apply(&self, params: &mut [T], grads: &[T], m: &mut [T], v: &mut [T]) {
        let n = params.len().min(grads.len()).min(m.len()).min(v.len());
        let (params, grads, m, v) = (&mut params[..n], &grads[..n], &mut m[..n], &mut v[..n]);
        if self.flush {
            let zero = T::from_f32(0.0);
            let (tiny_g, tiny_m) = (T::from_f32(1e-15), T::from_f32(1e-30));
            for i in 0..n {
                let g = if grads[i].abs() < tiny_g {
                    zero
                } else {
                    grads[i]
                };
                let m1 = self.b1 * m[i] + self.one_b1 * g;
                let v1 = self.b2 * v[i] + self.one_b2 * g * g;
                let m1 = if m1.abs() < tiny_m { zero } else { m1 };
                let v1 = if v1 < tiny_m { zero } else { v1 };
                m[i] = m1;
                v[i] = v1;
                params[i] -= self.step * m1 / ((v1 * self.v_scale).sqrt() + self.eps);
            }
            return;
        }
        for i in 0..n {
            let g = grads[i];
            let m1 = self.b1 * m[i] + self.one_b1 * g;
            let v1 = self.b2 * v[i] + self.one_b2 * g * g;
            m[i] = m1;
            v[i] = v1;
            params[i] -= self.step * m1 / ((v1 * self.v_scale).sqrt() + self.eps);
        }
    }
}
