//! The flags more than one command takes: the task (`--env` and its settings), the variant,
//! the head, activations, the learner and protocol, and the estimator's parameters.

use clap::ValueEnum;
use phaserl_export::{Activation, MIN_CONTROL_POINTS, Variant};

use crate::{Error, Result};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(super) enum VariantArg {
    Np,
    Ip,
    IpSincos,
    Phase,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(super) enum HeadArg {
    /// Discrete Q-values; the action is the argmax.
    Q,
    /// A continuous actor with tanh outputs scaled to the action bounds.
    Actor,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(super) enum ActivationArg {
    Linear,
    Relu,
    Tanh,
}

impl From<ActivationArg> for Activation {
    fn from(a: ActivationArg) -> Self {
        match a {
            ActivationArg::Linear => Activation::Linear,
            ActivationArg::Relu => Activation::Relu,
            ActivationArg::Tanh => Activation::Tanh,
        }
    }
}

impl From<VariantArg> for Variant {
    fn from(v: VariantArg) -> Self {
        match v {
            VariantArg::Np => Variant::NoPhase,
            VariantArg::Ip => Variant::InputPhase,
            VariantArg::IpSincos => Variant::InputSinCos,
            VariantArg::Phase => Variant::Functioned {
                control_points: MIN_CONTROL_POINTS,
            },
        }
    }
}

/// The phase variant `--variant` and `--k` stand for (the variant checks `k`).
pub(super) fn variant_of(v: VariantArg, k: Option<usize>) -> Result<Variant> {
    with_control_points(Variant::from(v), k)
}

/// `v` with `--k` control points, refused in the flag's words where `k` does not fit it.
pub(super) fn with_control_points(v: Variant, k: Option<usize>) -> Result<Variant> {
    v.with_control_points(k)
        .map_err(|e| Error::Usage(format!("--k: {e}")))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(super) enum EnvArg {
    /// Freeway On-Ramp (cyclic reward); see --setting.
    Freeway,
    /// Flying with Wind (cyclic dynamics); see --p-wind and --directions.
    Wind,
    /// Gymnasium's Hopper-v5 on MuJoCo 3.17.0 (11 observations, 3 actions).
    #[value(name = "hopper-v5")]
    HopperV5,
    /// Gymnasium's Walker2d-v5 on MuJoCo 3.17.0 (17 observations, 6 actions).
    #[value(name = "walker2d-v5")]
    Walker2dV5,
}

impl EnvArg {
    /// The MuJoCo body, for the locomotion tasks.
    pub(super) fn body(self) -> Option<crate::envs::Body> {
        match self {
            EnvArg::HopperV5 => Some(crate::envs::Body::Hopper),
            EnvArg::Walker2dV5 => Some(crate::envs::Body::Walker2d),
            EnvArg::Freeway | EnvArg::Wind => None,
        }
    }

    /// The name `--env` takes.
    pub(super) fn name(self) -> &'static str {
        match self {
            EnvArg::Freeway => "freeway",
            EnvArg::Wind => "wind",
            EnvArg::HopperV5 => "hopper-v5",
            EnvArg::Walker2dV5 => "walker2d-v5",
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(super) enum AlgoArg {
    /// DQN (Mnih et al. 2015) on the current and two previous frames.
    Dqn,
    /// DRQN (Hausknecht and Stone 2015): a GRU first hidden layer, the current frame only.
    Drqn,
    /// DDPG (Lillicrap et al. 2015), as the paper ran it: the MuJoCo tasks.
    Ddpg,
    /// TD3 (Fujimoto et al. 2018): DDPG with twin critics, a delayed actor and target noise.
    Td3,
}

/// The task a command runs on.
#[derive(clap::Args, Debug, Clone)]
pub(super) struct EnvArgs {
    /// The task.
    #[arg(long, value_enum)]
    pub(super) env: EnvArg,
    /// Freeway reward setting omega1:omega2,phi1:phi2 (default 8:8,pi:0).
    #[arg(long)]
    pub(super) setting: Option<String>,
    /// Flying with Wind: probability that the wind pushes (default 0.6).
    #[arg(long)]
    pub(super) p_wind: Option<f32>,
    /// Flying with Wind: number of wind directions (default 8).
    #[arg(long)]
    pub(super) directions: Option<u32>,
}

impl EnvArgs {
    pub(super) fn spec(&self) -> Result<crate::experiments::run::EnvSpec> {
        use crate::experiments::run::EnvSpec;
        let not_for = |flag: &str, task: &str| {
            Err(Error::Usage(format!(
                "{flag}: only for {task}, not --env {}",
                self.env.name()
            )))
        };
        if self.env != EnvArg::Freeway && self.setting.is_some() {
            return not_for("--setting", "Freeway");
        }
        if self.env != EnvArg::Wind && (self.p_wind.is_some() || self.directions.is_some()) {
            return not_for("--p-wind and --directions", "Flying with Wind");
        }
        Ok(match self.env {
            EnvArg::Freeway => {
                let setting = self.setting.as_deref().unwrap_or("8:8,pi:0");
                EnvSpec::Freeway {
                    setting: crate::envs::NamedSetting::parse(setting)?,
                }
            }
            EnvArg::Wind => EnvSpec::Wind {
                p_wind: self.p_wind.unwrap_or(0.6),
                directions: self.directions.unwrap_or(8),
            },
            EnvArg::HopperV5 => EnvSpec::Locomotion {
                body: crate::envs::Body::Hopper,
            },
            EnvArg::Walker2dV5 => EnvSpec::Locomotion {
                body: crate::envs::Body::Walker2d,
            },
        })
    }
}

/// `HEIGHT,VELOCITY,N,LOW,HIGH` as estimator parameters.
pub(super) fn parse_estimator(s: &str) -> Result<phaserl_export::EstimatorSpec> {
    let bad = || {
        Error::Usage(format!(
            "--estimator {s:?}: give HEIGHT,VELOCITY,N,LOW,HIGH"
        ))
    };
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [h, v, n, low, high] = parts[..] else {
        return Err(bad());
    };
    let spec = phaserl_export::EstimatorSpec {
        height_index: h.parse().map_err(|_| bad())?,
        velocity_index: v.parse().map_err(|_| bad())?,
        phases: n.parse().map_err(|_| bad())?,
        low: low.parse().map_err(|_| bad())?,
        high: high.parse().map_err(|_| bad())?,
    };
    spec.validate()
        .map_err(|e| Error::Usage(format!("--estimator {s:?}: {e}")))?;
    Ok(spec)
}
