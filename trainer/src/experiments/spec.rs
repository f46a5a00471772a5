//! One training run as its settings, written once: [`RunSpec`] is what `train`'s flags say,
//! what a run folder's `config.toml` holds, what a sweep's plan line passes and what
//! `phaserl.train` takes from Python. Each of them is made from, or read into, this one type,
//! so they say the same thing in the same words: a TOML key is a flag's name with `_` for
//! `-`, and a value reads back as the value it was written from.
//!
//! A `RunSpec` is what a person writes, so every field may be absent (the learner's default
//! then applies). The plan (`cli::train`) resolves it into the run it defines, refusing
//! settings that do nothing for the chosen learner, and writes that run back as a `RunSpec`
//! with every value filled in: the run folder's `config.toml`.

use std::fmt::Write as _;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::algos::actor_critic::ActorCriticConfig;
use crate::algos::ddpg::CriticAction;
use crate::algos::dqn::DqnConfig;
use crate::algos::drqn::SequenceConfig;
use crate::{Error, Result};

/// A setting's value as TOML and as a flag's argument.
trait Setting {
    /// The TOML value (`"text"`, `12`, `0.001`, `true`).
    fn toml(&self) -> String;
    /// The flag's argument, or `None` for a bare flag (`--huber`).
    fn argument(&self) -> Option<String>;
}

impl Setting for String {
    fn toml(&self) -> String {
        let mut quoted = String::with_capacity(self.len() + 2);
        quoted.push('"');
        for c in self.chars() {
            match c {
                '"' => quoted.push_str("\\\""),
                '\\' => quoted.push_str("\\\\"),
                c if c.is_control() => {
                    let _ = write!(quoted, "\\u{:04X}", u32::from(c));
                }
                c => quoted.push(c),
            }
        }
        quoted.push('"');
        quoted
    }
    fn argument(&self) -> Option<String> {
        Some(self.clone())
    }
}

impl Setting for PathBuf {
    fn toml(&self) -> String {
        self.display().to_string().toml()
    }
    fn argument(&self) -> Option<String> {
        Some(self.display().to_string())
    }
}

macro_rules! integer_setting {
    ($($t:ty),*) => {$(
        impl Setting for $t {
            fn toml(&self) -> String {
                self.to_string()
            }
            fn argument(&self) -> Option<String> {
                Some(self.to_string())
            }
        }
    )*};
}
integer_setting!(u32, u64, usize);

macro_rules! float_setting {
    ($($t:ty),*) => {$(
        impl Setting for $t {
            /// The shortest digits that read back as the same number, with a `.0` for a whole
            /// one (TOML's floats need it).
            fn toml(&self) -> String {
                let mut digits = self.to_string();
                if !digits.contains(['.', 'e', 'E', 'i', 'n']) {
                    digits.push_str(".0");
                }
                digits
            }
            fn argument(&self) -> Option<String> {
                Some(self.to_string())
            }
        }
    )*};
}
float_setting!(f32, f64);

impl Setting for bool {
    fn toml(&self) -> String {
        self.to_string()
    }
    fn argument(&self) -> Option<String> {
        None
    }
}

/// Defines [`RunSpec`] from one list of settings: the struct, and the walk over its fields in
/// that order that both the TOML and the flags are written from.
macro_rules! run_spec {
    ($($(#[$attr:meta])* $field:ident: $ty:ty,)*) => {
        /// One training run's settings: `train`'s flags, a run's `config.toml`, a plan line, the
        /// settings `phaserl.train` takes (see the module's documentation). Every field is
        /// optional; an unknown TOML key is refused.
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[cfg_attr(feature = "cli", derive(clap::Args))]
        #[serde(deny_unknown_fields)]
        pub struct RunSpec {
            $($(#[$attr])* pub $field: Option<$ty>,)*
        }

        impl RunSpec {
            /// The settings given, in order: the flag's name and the value.
            fn entries(&self) -> Vec<(&'static str, &dyn Setting)> {
                let mut entries: Vec<(&'static str, &dyn Setting)> = Vec::new();
                $(
                    if let Some(v) = &self.$field {
                        entries.push((stringify!($field), v));
                    }
                )*
                entries
            }
        }
    };
}

run_spec! {
    /// DDPG/TD3: go on from the last checkpoint of the run in this folder, which must hold its
    /// config.toml and checkpoint.bin: the branch takes everything from it (task, learner,
    /// hyperparameters, seed, evaluations) and changes only --variant, --critic-variant, --k,
    /// --lr-scale and, for networks that start reading the phase, the estimator (default:
    /// thresholds from the parent's motion).
    #[cfg_attr(feature = "cli", arg(long, value_name = "RUN", conflicts_with_all = [
        "env", "setting", "p_wind", "directions", "algo", "seed", "protocol", "actor_lr",
        "critic_lr", "tau", "critic_action", "eval_every", "eval_episodes", "eval_seed", "lr",
        "gamma", "batch", "target_period", "epsilon_decay", "epsilon_end", "learning_starts",
        "updates_per_step", "huber", "sequence_length", "burn_in",
    ]))]
    branch_from: PathBuf,
    /// With --branch-from: refuse a parent whose checkpoint is not at this step (what a
    /// branch's config.toml records).
    #[cfg_attr(feature = "cli", arg(long, requires = "branch_from"))]
    parent_step: u64,
    /// With --branch-from: refuse a parent whose checkpoint does not carry this CRC-32
    /// (8 hex digits, what a branch's config.toml records).
    #[cfg_attr(feature = "cli", arg(long, requires = "branch_from"))]
    parent_crc32: String,
    /// The task (required, except for a branch, which trains on its parent's).
    #[cfg_attr(feature = "cli", arg(long, value_parser = choices(TASKS)))]
    env: String,
    /// The learning algorithm (default dqn).
    #[cfg_attr(feature = "cli", arg(long, value_parser = choices(ALGOS)))]
    algo: String,
    /// How the phase enters the network (default phase; a branch's default: its parent's).
    #[cfg_attr(feature = "cli", arg(long, value_parser = choices(VARIANTS)))]
    variant: String,
    /// Control points of a `phase` network (default 4).
    #[cfg_attr(feature = "cli", arg(long))]
    k: usize,
    /// Seed of everything random in the run (default 1).
    #[cfg_attr(feature = "cli", arg(long))]
    seed: u64,
    /// Freeway reward setting omega1:omega2,phi1:phi2 (default 8:8,pi:0).
    #[cfg_attr(feature = "cli", arg(long))]
    setting: String,
    /// Flying with Wind: probability that the wind pushes (default 0.6).
    #[cfg_attr(feature = "cli", arg(long))]
    p_wind: f32,
    /// Flying with Wind: number of wind directions (default 8).
    #[cfg_attr(feature = "cli", arg(long))]
    directions: u32,
    /// DDPG/TD3: how the phase enters the critics, where it differs from --variant (np: the
    /// phase in the actor alone).
    #[cfg_attr(feature = "cli", arg(long, value_parser = choices(VARIANTS)))]
    critic_variant: String,
    /// DDPG/TD3: the paper's training protocol (default s).
    #[cfg_attr(feature = "cli", arg(long, value_parser = choices(PROTOCOLS)))]
    protocol: String,
    /// Environment steps (default: the paper's 50,000). With --algo ddpg or td3 the short
    /// budget S, which --protocol scales (default: Table 3's S, 50,000, so L is 200,000).
    /// With --branch-from, the branch's own steps after its parent's (0 writes the policy it
    /// starts from).
    #[cfg_attr(feature = "cli", arg(long))]
    steps: u64,
    /// DDPG/TD3: the phase estimator HEIGHT,VELOCITY,N,LOW,HIGH for ip, ip-sincos and phase
    /// under S and L.
    #[cfg_attr(feature = "cli", arg(long, conflicts_with = "estimator_from"))]
    estimator: String,
    /// DDPG/TD3: derive the estimator's thresholds from this trained np policy's motion.
    #[cfg_attr(feature = "cli", arg(long, value_name = "NP_POLICY"))]
    estimator_from: PathBuf,
    /// With --branch-from: both learning rates are the parent's times this (default 1).
    #[cfg_attr(feature = "cli", arg(long, requires = "branch_from"))]
    lr_scale: f64,
    /// Adam learning rate.
    #[cfg_attr(feature = "cli", arg(long))]
    lr: f64,
    /// DDPG/TD3: actor learning rate.
    #[cfg_attr(feature = "cli", arg(long))]
    actor_lr: f64,
    /// DDPG/TD3: critic learning rate.
    #[cfg_attr(feature = "cli", arg(long))]
    critic_lr: f64,
    /// DDPG/TD3: soft target update rate.
    #[cfg_attr(feature = "cli", arg(long))]
    tau: f32,
    /// Discount.
    #[cfg_attr(feature = "cli", arg(long))]
    gamma: f32,
    /// Minibatch size.
    #[cfg_attr(feature = "cli", arg(long))]
    batch: usize,
    /// Steps between target-network copies.
    #[cfg_attr(feature = "cli", arg(long))]
    target_period: u64,
    /// Steps over which epsilon decays to its final value.
    #[cfg_attr(feature = "cli", arg(long))]
    epsilon_decay: u64,
    /// Final exploration rate.
    #[cfg_attr(feature = "cli", arg(long))]
    epsilon_end: f32,
    /// Steps of exploration before learning starts.
    #[cfg_attr(feature = "cli", arg(long))]
    learning_starts: u64,
    /// Gradient updates per environment step.
    #[cfg_attr(feature = "cli", arg(long))]
    updates_per_step: u32,
    /// Huber loss (delta 1) instead of the paper's squared error.
    #[cfg_attr(feature = "cli", arg(long, num_args = 0, default_missing_value = "true"))]
    huber: bool,
    /// DRQN: steps per training sequence (default 8).
    #[cfg_attr(feature = "cli", arg(long))]
    sequence_length: usize,
    /// DRQN: leading steps of each sequence left out of the loss (default 0).
    #[cfg_attr(feature = "cli", arg(long))]
    burn_in: usize,
    /// DDPG/TD3: where the critic takes the action in (default: first-layer for DDPG, as its
    /// paper and this one did; input for TD3, as Fujimoto et al. did).
    #[cfg_attr(feature = "cli", arg(long, value_parser = choices(CRITIC_ACTIONS)))]
    critic_action: String,
    /// DDPG/TD3: evaluate the current actor through the runtime every N environment steps,
    /// appending `env_step,mean_return,mean_steps` to OUT/eval.csv (default 10,000; 0: never).
    #[cfg_attr(feature = "cli", arg(long, value_name = "N"))]
    eval_every: u64,
    /// DDPG/TD3: greedy episodes per evaluation during training (default 10).
    #[cfg_attr(feature = "cli", arg(long, value_name = "M"))]
    eval_episodes: usize,
    /// DDPG/TD3: seed of the evaluation environment during training (default 54321).
    #[cfg_attr(feature = "cli", arg(long))]
    eval_seed: u64,
    /// DDPG/TD3: 2 runs each update's independent passes side by side on a second core (the
    /// results are the same bits at any count; default 1).
    #[cfg_attr(feature = "cli", arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..)))]
    threads: usize,
    /// Steps between checkpoints written to OUT/checkpoint.bin (0: none; default 10,000).
    #[cfg_attr(feature = "cli", arg(long))]
    checkpoint_every: u64,
}

/// `--env`'s values.
pub const TASKS: &[(&str, &str)] = &[
    ("freeway", "Freeway On-Ramp (cyclic reward); see --setting"),
    (
        "wind",
        "Flying with Wind (cyclic dynamics); see --p-wind and --directions",
    ),
    (
        "hopper-v5",
        "Gymnasium's Hopper-v5 on MuJoCo 3.17.0 (11 observations, 3 actions)",
    ),
    (
        "walker2d-v5",
        "Gymnasium's Walker2d-v5 on MuJoCo 3.17.0 (17 observations, 6 actions)",
    ),
];
/// `--algo`'s values.
pub const ALGOS: &[(&str, &str)] = &[
    (
        "dqn",
        "DQN (Mnih et al. 2015) on the current and two previous frames",
    ),
    (
        "drqn",
        "DRQN (Hausknecht and Stone 2015): a GRU first hidden layer, the current frame only",
    ),
    (
        "ddpg",
        "DDPG (Lillicrap et al. 2015), as the paper ran it: the MuJoCo tasks",
    ),
    (
        "td3",
        "TD3 (Fujimoto et al. 2018): DDPG with twin critics, a delayed actor and target noise",
    ),
];
/// `--variant`'s values.
pub const VARIANTS: &[(&str, &str)] = &[
    ("np", "no phase"),
    ("ip", "the phase as an input, p / 2pi"),
    ("ip-sincos", "the phase as two inputs, sin p and cos p"),
    (
        "phase",
        "phase-functioned weights, a cyclic spline over --k control points",
    ),
];
/// `--protocol`'s values.
pub const PROTOCOLS: &[(&str, &str)] = &[
    ("s", "Short: --steps environment steps"),
    ("l", "Long: 4 x --steps"),
    (
        "ft",
        "Fine-tune: np for 70% of --steps, then phase from its weights at a tenth of the \
         learning rates for the rest, thresholds from the np agent's own motion",
    ),
];
/// `--critic-action`'s values.
pub const CRITIC_ACTIONS: &[(&str, &str)] = &[
    (
        "first-layer",
        "Beside the first hidden layer's output (Lillicrap et al.; this paper)",
    ),
    (
        "input",
        "With the observation at the critic's input (Fujimoto et al.'s TD3)",
    ),
];

/// A flag's values, with their help, for clap.
#[cfg(feature = "cli")]
fn choices(values: &'static [(&'static str, &'static str)]) -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(
        values
            .iter()
            .map(|&(name, help)| clap::builder::PossibleValue::new(name).help(help)),
    )
}

impl RunSpec {
    /// DQN's (and DRQN's) hyperparameters, each given one replacing `c`'s.
    pub fn apply_dqn(&self, c: &mut DqnConfig) {
        c.lr = self.lr.unwrap_or(c.lr);
        c.gamma = self.gamma.unwrap_or(c.gamma);
        c.batch = self.batch.unwrap_or(c.batch);
        c.target_period = self.target_period.unwrap_or(c.target_period);
        c.epsilon_decay = self.epsilon_decay.unwrap_or(c.epsilon_decay);
        c.epsilon_end = self.epsilon_end.unwrap_or(c.epsilon_end);
        c.learning_starts = self.learning_starts.unwrap_or(c.learning_starts);
        c.updates_per_step = self.updates_per_step.unwrap_or(c.updates_per_step);
        c.huber |= self.huber.unwrap_or(false);
    }

    /// How DRQN cuts its training sequences.
    pub fn sequence(&self) -> SequenceConfig {
        let d = SequenceConfig::default();
        SequenceConfig {
            length: self.sequence_length.unwrap_or(d.length),
            burn_in: self.burn_in.unwrap_or(d.burn_in),
        }
    }

    /// DDPG's and TD3's hyperparameters, each given one replacing `c`'s.
    pub fn apply_actor_critic(&self, c: &mut ActorCriticConfig) -> Result<()> {
        c.batch = self.batch.unwrap_or(c.batch);
        c.learning_starts = self.learning_starts.unwrap_or(c.learning_starts);
        let n = &mut c.nets;
        n.gamma = self.gamma.unwrap_or(n.gamma);
        n.actor_lr = self.actor_lr.unwrap_or(n.actor_lr);
        n.critic_lr = self.critic_lr.unwrap_or(n.critic_lr);
        n.tau = self.tau.unwrap_or(n.tau);
        if let Some(name) = &self.critic_action {
            n.critic_action = CriticAction::named(name).ok_or_else(|| {
                Error::Usage(format!("critic action {name:?}: first-layer or input"))
            })?;
        }
        Ok(())
    }

    /// The settings of DQN's (and DRQN's) hyperparameters `c`, every one written out.
    pub fn of_dqn(c: &DqnConfig) -> RunSpec {
        RunSpec {
            steps: Some(c.steps),
            lr: Some(c.lr),
            gamma: Some(c.gamma),
            batch: Some(c.batch),
            target_period: Some(c.target_period),
            epsilon_decay: Some(c.epsilon_decay),
            epsilon_end: Some(c.epsilon_end),
            learning_starts: Some(c.learning_starts),
            updates_per_step: Some(c.updates_per_step),
            huber: Some(c.huber),
            ..RunSpec::default()
        }
    }

    /// The settings of DDPG's or TD3's hyperparameters `c`, every one written out.
    pub fn of_actor_critic(c: &ActorCriticConfig) -> RunSpec {
        let n = &c.nets;
        RunSpec {
            actor_lr: Some(n.actor_lr),
            critic_lr: Some(n.critic_lr),
            tau: Some(n.tau),
            gamma: Some(n.gamma),
            batch: Some(c.batch),
            learning_starts: Some(c.learning_starts),
            critic_action: Some(n.critic_action.name().into()),
            ..RunSpec::default()
        }
    }

    /// Writes `dir/config.toml`, atomically: a header saying what the file is, the settings,
    /// and `note`, a comment on what no setting sets ([`dqn_note`], [`actor_critic_note`]).
    pub fn write_config(&self, dir: &std::path::Path, note: &str) -> Result<()> {
        let header = format!(
            "The configuration of this run, written by phaserl {}: every flag it used, \
             defaults included. `phaserl train --config config.toml --out NEW` trains it again.",
            env!("CARGO_PKG_VERSION")
        );
        let mut text = self.to_toml(&[&header]);
        let _ = writeln!(text, "# {note}");
        crate::files::policy_file::write_atomic(&dir.join("config.toml"), text.as_bytes())
    }

    /// Reads a `config.toml`; a key that is no setting is refused by name.
    pub fn from_toml(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| Error::Usage(e.message().to_owned()))
    }

    /// [`from_toml`](RunSpec::from_toml) of a parsed table.
    pub fn from_table(table: toml::Table) -> Result<Self> {
        table
            .try_into()
            .map_err(|e: toml::de::Error| Error::Usage(e.message().to_owned()))
    }

    /// The settings as `config.toml` holds them: a comment line for each of `comments`, then
    /// one `key = value` line per setting given, in the type's order. [`from_toml`] reads the
    /// text back as the same `RunSpec`.
    ///
    /// [`from_toml`]: RunSpec::from_toml
    pub fn to_toml(&self, comments: &[&str]) -> String {
        let mut text = String::new();
        for c in comments {
            let _ = writeln!(text, "# {c}");
        }
        for (key, value) in self.entries() {
            // A bare flag that is off is no setting.
            if value.argument().is_some() || value.toml() == "true" {
                let _ = writeln!(text, "{key} = {}", value.toml());
            }
        }
        text
    }

    /// The settings as `train`'s flags (`--key value`, a bare `--key` for a flag that is on),
    /// in the type's order: what `train --config` and a plan line pass.
    pub fn to_flags(&self) -> Vec<String> {
        let mut flags = Vec::new();
        for (key, value) in self.entries() {
            let flag = format!("--{}", key.replace('_', "-"));
            match value.argument() {
                Some(arg) => flags.extend([flag, arg]),
                None if value.toml() == "true" => flags.push(flag),
                None => {}
            }
        }
        flags
    }

    /// [`to_flags`](RunSpec::to_flags) as one line for `sh`: every argument that is not a
    /// plain word (a path, say) is single-quoted.
    pub fn to_shell(&self) -> String {
        let plain = |s: &str| {
            !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.,:+=@%".contains(c))
        };
        self.to_flags()
            .iter()
            .map(|a| {
                if plain(a) {
                    a.clone()
                } else {
                    format!("'{}'", a.replace('\'', "'\\''"))
                }
            })
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// What a DQN or DRQN run fixes that no setting sets, for `config.toml`'s last line.
pub fn dqn_note(algorithm: &str, c: &DqnConfig, frames: usize) -> String {
    format!(
        "Fixed for {algorithm} (no flag): hidden {:?}, replay {}, epsilon from {}, {frames} \
         frame(s).",
        c.hidden, c.replay, c.epsilon_start
    )
}

/// What a DDPG or TD3 run fixes that no setting sets, for `config.toml`'s last line.
pub fn actor_critic_note(c: &ActorCriticConfig) -> String {
    let n = &c.nets;
    format!(
        "Fixed for {} (no flag): hidden {:?}, replay {}, exploration {:?}, twin critics {}, \
         policy delay {}, target noise {} clipped to {}.",
        c.learner.name(),
        n.hidden,
        c.replay,
        c.exploration,
        n.twin_critics,
        n.policy_delay,
        n.target_noise,
        n.target_noise_clip
    )
}

/// The hyperparameter settings DQN reads ([`RunSpec::apply_dqn`]).
pub const DQN_SETTINGS: &[&str] = &[
    "lr",
    "gamma",
    "batch",
    "target_period",
    "epsilon_decay",
    "epsilon_end",
    "learning_starts",
    "updates_per_step",
    "huber",
];

/// The hyperparameter settings DDPG and TD3 read ([`RunSpec::apply_actor_critic`]).
pub const ACTOR_CRITIC_SETTINGS: &[&str] = &[
    "actor_lr",
    "critic_lr",
    "tau",
    "gamma",
    "batch",
    "learning_starts",
    "critic_action",
];

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> RunSpec {
        RunSpec {
            env: Some("freeway".into()),
            algo: Some("dqn".into()),
            variant: Some("phase".into()),
            k: Some(8),
            seed: Some(7),
            setting: Some("8:8,pi:0".into()),
            lr: Some(1e-4),
            gamma: Some(0.99),
            epsilon_end: Some(1.0),
            huber: Some(true),
            estimator_from: Some(PathBuf::from("runs/a b/policy.phrl")),
            parent_crc32: Some("odd \"quoted\" \\ \n".into()),
            ..RunSpec::default()
        }
    }

    /// What `to_toml` writes, `from_toml` reads back as the same settings, and `to_flags` says
    /// the same in flags.
    #[test]
    fn toml_and_flags_say_the_same_thing() {
        let spec = example();
        let text = spec.to_toml(&["a comment"]);
        assert!(text.starts_with("# a comment\n"), "{text}");
        assert!(text.contains("\nepsilon_end = 1.0\n"), "{text}");
        assert_eq!(RunSpec::from_toml(&text).unwrap(), spec);
        let flags = spec.to_flags();
        let value = |flag: &str| {
            let at = flags.iter().position(|f| f == flag).unwrap();
            flags[at + 1].clone()
        };
        assert_eq!(value("--setting"), "8:8,pi:0");
        assert_eq!(value("--lr").parse::<f64>().unwrap(), 1e-4);
        assert_eq!(value("--gamma").parse::<f32>().unwrap(), 0.99);
        assert_eq!(value("--parent-crc32"), "odd \"quoted\" \\ \n");
        assert!(flags.iter().any(|f| f == "--huber"));
        let off = RunSpec {
            huber: Some(false),
            ..RunSpec::default()
        };
        assert!(off.to_flags().is_empty() && off.to_toml(&[]).is_empty());
        assert!(
            spec.to_shell()
                .contains(" --estimator-from 'runs/a b/policy.phrl'")
        );
    }

    /// A key that is no setting (a typo) is refused, by name.
    #[test]
    fn unknown_keys_are_refused() {
        let e = RunSpec::from_toml("env = \"freeway\"\nlearning_rate = 0.1\n").unwrap_err();
        assert!(e.to_string().contains("learning_rate"), "{e}");
    }
}
