//! The layers' non-linearities and their gradients, elementwise and vectorised (pulp), with the
//! same bits as the scalar loops.

use phaserl_export::Activation;

use super::Scalar;

#[inline(always)]
fn act<T: Scalar>(a: Activation, x: T) -> T {
    match a {
        Activation::Linear => x,
        Activation::Relu => {
            if x > T::from_f32(0.0) {
                x
            } else {
                T::from_f32(0.0)
            }
        }
        Activation::Tanh => x.tanh(),
        Activation::Sigmoid => sigmoid(x),
    }
}

/// The logistic function as `(1 + tanh(x / 2)) / 2`, the runtime's form.
#[inline(always)]
pub(crate) fn sigmoid<T: Scalar>(x: T) -> T {
    (T::from_f32(1.0) + (x * T::from_f32(0.5)).tanh()) * T::from_f32(0.5)
}

/// Applies the activation to every value of `v` in place.
#[inline(always)]
pub(super) fn activate_all<T: Scalar>(a: Activation, v: &mut [T]) {
    match a {
        Activation::Linear => {}
        Activation::Relu => v.iter_mut().for_each(|x| *x = act(Activation::Relu, *x)),
        Activation::Tanh => v.iter_mut().for_each(|x| *x = x.tanh()),
        Activation::Sigmoid => v.iter_mut().for_each(|x| *x = sigmoid(*x)),
    }
}

/// The activation's derivative, from its output.
#[inline(always)]
fn act_grad<T: Scalar>(a: Activation, y: T) -> T {
    match a {
        Activation::Linear => T::from_f32(1.0),
        Activation::Relu => T::from_f32(if y > T::from_f32(0.0) { 1.0 } else { 0.0 }),
        Activation::Tanh => T::from_f32(1.0) - y * y,
        Activation::Sigmoid => y * (T::from_f32(1.0) - y),
    }
}

/// `dy *= act'(y)` elementwise: one loop per activation, so each one vectorises.
pub(super) struct ActivationGrad<'a, T> {
    pub(super) activation: Activation,
    pub(super) dy: &'a mut [T],
    pub(super) y: &'a [T],
}

impl<T: Scalar> pulp::WithSimd for ActivationGrad<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let n = self.dy.len().min(self.y.len());
        let (dy, y) = (&mut self.dy[..n], &self.y[..n]);
        match self.activation {
            Activation::Linear => {}
            Activation::Relu => {
                for i in 0..n {
                    dy[i] *= act_grad(Activation::Relu, y[i]);
                }
            }
            Activation::Tanh => {
                for i in 0..n {
                    dy[i] *= act_grad(Activation::Tanh, y[i]);
                }
            }
            Activation::Sigmoid => {
                for i in 0..n {
                    dy[i] *= act_grad(Activation::Sigmoid, y[i]);
                }
            }
        }
    }
}

/// `y = act(y + b)` for every row of `y` (`b` is one row): a dense layer's GEMM epilogue.
pub(super) struct BiasActivation<'a, T> {
    pub(super) activation: Activation,
    pub(super) y: &'a mut [T],
    pub(super) b: &'a [T],
}

impl<T: Scalar> pulp::WithSimd for BiasActivation<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let out = self.b.len();
        if out == 0 {
            return;
        }
        for row in self.y.chunks_exact_mut(out) {
            for (v, &bo) in row.iter_mut().zip(self.b) {
                *v += bo;
            }
            activate_all(self.activation, row);
        }
    }
}

/// `sums += row` for every row of `rows` (`sums` is one row), rows in order: a bias gradient.
pub(super) struct RowSums<'a, T> {
    pub(super) sums: &'a mut [T],
    pub(super) rows: &'a [T],
}

impl<T: Scalar> pulp::WithSimd for RowSums<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let out = self.sums.len();
        if out == 0 {
            return;
        }
        for row in self.rows.chunks_exact(out) {
            for (g, &d) in self.sums.iter_mut().zip(row) {
                *g += d;
            }
        }
    }
}
