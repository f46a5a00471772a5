//! What a policy file says about the network, decoded with postcard without an allocator.

use core::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::{Error, MAX_CONTROL_POINTS, MAX_LAYERS, MIN_CONTROL_POINTS};

/// How the phase reaches the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Variant {
    /// `np`: the phase is ignored.
    NoPhase,
    /// `ip`: `p / 2pi` (with `p` wrapped into `[0, 2pi)`) is appended to the observation.
    InputPhase,
    /// `ip-sincos`: `(sin p, cos p)` is appended to the observation.
    InputSinCos,
    /// `phase`: every layer's weights are a cyclic Catmull-Rom spline over `control_points` sets.
    Functioned {
        /// Number of control points `k` (at least 4).
        control_points: u16,
    },
    /// `phase` precomputed: `samples` weight sets taken from a `phase` network's spline at the
    /// phases `2pi s / samples`, evaluated by nearest sample or by linear interpolation
    /// between the two around the phase (format version 3). Cheaper per action than the
    /// spline, at the cost of flash and a small error between samples.
    Table {
        /// Weight sets stored per layer (2 to 1024).
        samples: u16,
        /// How a phase between samples is served.
        interpolation: Interpolation,
    },
}

/// How a phase table serves a phase between two samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Interpolation {
    /// The closest sample's weights (one weight set read per layer).
    Nearest,
    /// The two samples around the phase, mixed linearly (two weight sets read per layer).
    Linear,
}

/// Most samples a phase table may have.
pub const MAX_TABLE_SAMPLES: u16 = 1024;

impl Variant {
    /// `phase` with `k` control points: the one place where `k`'s range, 4 to 64, is checked.
    pub fn functioned(k: usize) -> crate::Result<Self> {
        match u16::try_from(k) {
            Ok(control_points)
                if (MIN_CONTROL_POINTS..=MAX_CONTROL_POINTS).contains(&control_points) =>
            {
                Ok(Variant::Functioned { control_points })
            }
            _ => Err(Error::ControlPoints(k)),
        }
    }

    /// This variant with `k` control points, when `k` is given: a `phase` variant takes any
    /// `k` in range; the others have no control points and refuse one.
    pub fn with_control_points(self, k: Option<usize>) -> crate::Result<Self> {
        match (self, k) {
            (_, None) => Ok(self),
            (Variant::Functioned { .. }, Some(k)) => Variant::functioned(k),
            (_, Some(_)) => Err(Error::ControlPointsNotPhase),
        }
    }

    /// Weight sets stored per layer: `k` for `phase`, one otherwise.
    pub fn control_points(&self) -> usize {
        match *self {
            Variant::Functioned { control_points } => usize::from(control_points),
            Variant::Table { samples, .. } => usize::from(samples),
            _ => 1,
        }
    }

    /// Inputs the variant appends to the observation.
    pub fn extra_inputs(&self) -> usize {
        match self {
            Variant::InputPhase => 1,
            Variant::InputSinCos => 2,
            Variant::NoPhase | Variant::Functioned { .. } | Variant::Table { .. } => 0,
        }
    }

    /// The name used on the command line and in JSON: `np`, `ip`, `ip-sincos`, `phase`, and
    /// `phase-table-nearest` or `phase-table-linear` for precomputed tables.
    pub fn name(&self) -> &'static str {
        match self {
            Variant::NoPhase => "np",
            Variant::InputPhase => "ip",
            Variant::InputSinCos => "ip-sincos",
            Variant::Functioned { .. } => "phase",
            Variant::Table {
                interpolation: Interpolation::Nearest,
                ..
            } => "phase-table-nearest",
            Variant::Table {
                interpolation: Interpolation::Linear,
                ..
            } => "phase-table-linear",
        }
    }

    pub(crate) fn validate(&self) -> crate::Result<()> {
        if let Variant::Functioned { control_points } = *self {
            Variant::functioned(usize::from(control_points))?;
        }
        if let Variant::Table { samples, .. } = *self
            && !(2..=MAX_TABLE_SAMPLES).contains(&samples)
        {
            return Err(crate::Error::Shape("table samples must be in 2..=1024"));
        }
        Ok(())
    }
}

/// The names the command line, a run's `config.toml` and Python use: `np`, `ip`, `ip-sincos`
/// and `phase` (with 4 control points; [`Variant::with_control_points`] sets another `k`).
impl FromStr for Variant {
    type Err = Error;

    fn from_str(name: &str) -> crate::Result<Self> {
        match name {
            "np" => Ok(Variant::NoPhase),
            "ip" => Ok(Variant::InputPhase),
            "ip-sincos" => Ok(Variant::InputSinCos),
            "phase" => Variant::functioned(usize::from(MIN_CONTROL_POINTS)),
            _ => Err(Error::UnknownVariant),
        }
    }
}

/// How a file stores its layers' weights (biases, normalisation and bounds are always f32).
///
/// Quantized weights are decoded to f32 exactly and every sum stays f32 in the runtime's fixed
/// order, so a quantized policy is as deterministic across builds and targets as an f32 one;
/// it acts like its f32 original only approximately.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum WeightEncoding {
    /// IEEE binary32, 4 bytes a weight (every version).
    #[default]
    F32,
    /// IEEE binary16, 2 bytes a weight (version 4), widened to f32 exactly.
    F16,
    /// Signed bytes with one f32 scale per output row (symmetric: `w = q * scale`,
    /// `q` in `-127..=127`), a byte a weight (version 4).
    I8,
}

impl WeightEncoding {
    /// Bytes one weight takes.
    pub const fn bytes(self) -> usize {
        match self {
            WeightEncoding::F32 => 4,
            WeightEncoding::F16 => 2,
            WeightEncoding::I8 => 1,
        }
    }

    /// The name used on the command line and in JSON: `f32`, `f16`, `i8`.
    pub fn name(self) -> &'static str {
        match self {
            WeightEncoding::F32 => "f32",
            WeightEncoding::F16 => "f16",
            WeightEncoding::I8 => "i8",
        }
    }
}

/// A layer's elementwise non-linearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    /// The identity.
    Linear,
    /// `max(x, 0)`.
    Relu,
    /// The hyperbolic tangent.
    Tanh,
    /// The logistic function, computed as `(1 + tanh(x / 2)) / 2` (a GRU's gates use it).
    Sigmoid,
}

impl Activation {
    /// The name used in JSON: `linear`, `relu`, `tanh`.
    pub fn name(&self) -> &'static str {
        match self {
            Activation::Linear => "linear",
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
            Activation::Sigmoid => "sigmoid",
        }
    }
}

/// One dense layer: `outputs x inputs` weights and `outputs` biases per control point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DenseSpec {
    /// Input width.
    pub inputs: u32,
    /// Output width.
    pub outputs: u32,
    /// Non-linearity applied to the outputs.
    pub activation: Activation,
}

/// One GRU layer (the paper's equation 4): update, reset and candidate gates, each
/// `hidden x (hidden + inputs)` weights acting on `[h, x]` plus `hidden` biases, per control
/// point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GruSpec {
    /// Input width.
    pub inputs: u32,
    /// Hidden (and output) width.
    pub hidden: u32,
}

/// One layer of the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LayerSpec {
    /// A dense layer.
    Dense(DenseSpec),
    /// A GRU layer; its output is its new hidden state.
    Gru(GruSpec),
}

impl LayerSpec {
    /// Input width.
    pub fn inputs(&self) -> usize {
        match self {
            LayerSpec::Dense(d) => d.inputs as usize,
            LayerSpec::Gru(g) => g.inputs as usize,
        }
    }

    /// Output width.
    pub fn outputs(&self) -> usize {
        match self {
            LayerSpec::Dense(d) => d.outputs as usize,
            LayerSpec::Gru(g) => g.hidden as usize,
        }
    }

    /// Values of runtime buffer the layer needs: its outputs, or for a GRU the joined `[h, x]`
    /// and two gates (`3 hidden + inputs`).
    pub fn buffer_width(&self) -> usize {
        match self {
            LayerSpec::Dense(d) => d.outputs as usize,
            LayerSpec::Gru(g) => 3 * g.hidden as usize + g.inputs as usize,
        }
    }

    /// Hidden-state values the layer keeps between steps.
    pub fn state_len(&self) -> usize {
        match self {
            LayerSpec::Dense(_) => 0,
            LayerSpec::Gru(g) => g.hidden as usize,
        }
    }
}

/// What the network's outputs mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Head {
    /// One value per discrete action; the greedy action is the argmax.
    QValues,
    /// A continuous action: the outputs (in `[-1, 1]` after a tanh) are mapped onto the action
    /// bounds stored in the payload.
    Actor,
}

/// Parameters of the height-band phase estimator, for tasks whose phase the device computes
/// itself from its observation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatorSpec {
    /// Observation entry holding the height.
    pub height_index: u32,
    /// Observation entry holding the vertical velocity.
    pub velocity_index: u32,
    /// Number of discrete phases `n` (even, at least 2).
    pub phases: u32,
    /// At or below this height the phase is 0.
    pub low: f32,
    /// At or above this height the phase is pi.
    pub high: f32,
}

impl EstimatorSpec {
    /// The parameters' own consistency (whether the entries exist is the header's check): an
    /// even number of phases, at least 2, and finite thresholds with `low < high` whose
    /// difference is finite too (the bands divide by it). The one check the reader, the runtime
    /// and the trainer's command line all use.
    pub fn validate(&self) -> crate::Result<()> {
        if self.phases < 2 || !self.phases.is_multiple_of(2) {
            return Err(crate::Error::Value(
                "estimator phases must be even and at least 2",
            ));
        }
        if !(self.low.is_finite()
            && self.high.is_finite()
            && self.low < self.high
            && (self.high - self.low).is_finite())
        {
            return Err(crate::Error::Value(
                "estimator thresholds must be finite, with low < high and a finite difference",
            ));
        }
        Ok(())
    }
}

/// Where a policy came from. Informational: nothing in the runtime depends on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance<'a> {
    /// Environment name, e.g. `freeway`.
    pub environment: &'a str,
    /// Algorithm name, e.g. `dqn`, or `init` for an untrained policy.
    pub algorithm: &'a str,
    /// Seed of the run that produced the weights.
    pub seed: u64,
    /// Environment steps of training behind the weights.
    pub training_steps: u64,
    /// Version of the trainer that wrote the file.
    pub trainer_version: &'a str,
}

/// Everything in a policy file except the numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header<'a> {
    /// How the phase enters the network.
    pub variant: Variant,
    /// What the outputs mean.
    pub head: Head,
    /// Observation width the caller passes (before any phase input is appended).
    pub observation_dim: u32,
    /// Whether the payload holds a per-entry mean and standard deviation for the observation.
    pub observation_norm: bool,
    /// The layers, input to output.
    pub layers: heapless::Vec<LayerSpec, MAX_LAYERS>,
    /// The phase estimator, if the device computes the phase from the observation.
    pub estimator: Option<EstimatorSpec>,
    /// Where the weights came from.
    #[serde(borrow)]
    pub provenance: Provenance<'a>,
}

impl Header<'_> {
    /// Width of the network's input: the observation plus the variant's phase inputs.
    pub fn network_inputs(&self) -> usize {
        self.observation_dim as usize + self.variant.extra_inputs()
    }

    /// Width of the network's output.
    pub fn network_outputs(&self) -> usize {
        self.layers.last().map_or(0, LayerSpec::outputs)
    }

    /// Hidden-state values a recurrent network keeps between steps (0 for a feed-forward one).
    pub fn state_len(&self) -> usize {
        self.layers.iter().map(LayerSpec::state_len).sum()
    }

    /// The widest activation vector the network produces, input included: the capacity a
    /// runtime buffer needs.
    pub fn max_width(&self) -> usize {
        self.layers
            .iter()
            .map(LayerSpec::buffer_width)
            .fold(self.network_inputs(), usize::max)
    }

    /// Checks that the shapes chain and fit the format's limits.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::Error::Shape;
        self.variant.validate()?;
        if self.observation_dim == 0 {
            return Err(Shape("observation width is zero"));
        }
        let first = self.layers.first().ok_or(Shape("network has no layers"))?;
        if first.inputs() != self.network_inputs() {
            return Err(Shape(
                "first layer's inputs differ from observation plus phase inputs",
            ));
        }
        for pair in self.layers.windows(2) {
            if pair[0].outputs() != pair[1].inputs() {
                return Err(Shape(
                    "a layer's inputs differ from the previous layer's outputs",
                ));
            }
        }
        if self
            .layers
            .iter()
            .any(|l| l.inputs() == 0 || l.outputs() == 0)
        {
            return Err(Shape("a layer has zero width"));
        }
        if let Some(est) = &self.estimator {
            if est.height_index >= self.observation_dim
                || est.velocity_index >= self.observation_dim
            {
                return Err(Shape(
                    "estimator reads an observation entry that does not exist",
                ));
            }
            est.validate()?;
        }
        Ok(())
    }
}
