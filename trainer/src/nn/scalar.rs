/// The float types the networks run in: f32 for training, f64 for gradient checks.
pub trait Scalar: faer::traits::RealField + Copy + Default + Send + Sync + 'static {
    /// Converts from f32.
    fn from_f32(v: f32) -> Self;
    /// Converts from f64.
    fn from_f64(v: f64) -> Self;
    /// Converts to f32 (rounding).
    fn to_f32(self) -> f32;
    /// Converts to f64 (exactly).
    fn to_f64(self) -> f64;
    /// The hyperbolic tangent (libm's, as in the runtime).
    fn tanh(self) -> Self;
    /// The square root.
    fn sqrt(self) -> Self;
    /// The smallest positive normal value.
    fn min_positive() -> Self;
    /// The absolute value.
    fn abs(self) -> Self;
}

impl Scalar for f32 {
    fn from_f32(v: f32) -> Self {
        v
    }
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f32(self) -> f32 {
        self
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn tanh(self) -> Self {
        libm::tanhf(self)
    }
    fn sqrt(self) -> Self {
        self.sqrt()
    }
    fn min_positive() -> Self {
        Self::MIN_POSITIVE
    }
    fn abs(self) -> Self {
        self.abs()
    }
}

impl Scalar for f64 {
    fn from_f32(v: f32) -> Self {
        f64::from(v)
    }
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f32(self) -> f32 {
        self as f32
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn tanh(self) -> Self {
        libm::tanh(self)
    }
    fn sqrt(self) -> Self {
        self.sqrt()
    }
    fn min_positive() -> Self {
        Self::MIN_POSITIVE
    }
    fn abs(self) -> Self {
        self.abs()
    }
}
