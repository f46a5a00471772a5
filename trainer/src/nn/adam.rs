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
    /// spreading it over `threads` threads gives the same bits as one.
    pub fn step(&mut self, params: &mut [T], grads: &[T], threads: usize) {
        use rayon::prelude::*;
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
        };
        if threads <= 1 {
            c.apply(params, grads, &mut self.m, &mut self.v);
            return;
        }
        let chunk = params.len().div_ceil(threads).max(1);
        params
            .par_chunks_mut(chunk)
            .zip(grads.par_chunks(chunk))
            .zip(
                self.m
                    .par_chunks_mut(chunk)
                    .zip(self.v.par_chunks_mut(chunk)),
            )
            .for_each(|((p, g), (m, v))| c.apply(p, g, m, v));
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
}

impl<T: Scalar> AdamStep<T> {
    fn apply(&self, params: &mut [T], grads: &[T], m: &mut [T], v: &mut [T]) {
        for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
            *m = self.b1 * *m + self.one_b1 * g;
            *v = self.b2 * *v + self.one_b2 * g * g;
            *p -= self.step * *m / ((*v * self.v_scale).sqrt() + self.eps);
        }
    }
}
