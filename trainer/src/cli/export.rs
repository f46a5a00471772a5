//! `phaserl export`: a phase table, 16- and 8-bit weights, or integer execution calibrated on
//! the policy's own rollouts.

use std::path::PathBuf;

use clap::ValueEnum;
use phaserl_export::PolicyFile;

use crate::cli::args::{EnvArg, EnvArgs};
use crate::cli::output::check_output;
use crate::experiments::run::EnvSpec;
use crate::{Error, Result, files::policy_file};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum InterpArg {
    /// The nearest sample's weights: a plain network's cost per action.
    Nearest,
    /// Linear interpolation between the two samples around the phase.
    Linear,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum WeightsArg {
    /// IEEE binary32, 4 bytes a weight.
    F32,
    /// IEEE binary16, 2 bytes a weight.
    F16,
    /// A signed byte a weight, with one f32 scale per output row.
    I8,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum ActivationsArg {
    /// f32 activations: every sum in f32 (weights widened).
    F32,
    /// int8 activations: dense layers in integer arithmetic (format version 5).
    I8,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum RoundingArg {
    /// Every weight to its nearest step.
    Nearest,
    /// GPTQ: each weight's rounding error taken up by the row's later weights, weighed by the
    /// calibration inputs' second moments.
    Gptq,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(clap::Args, Debug)]
pub(super) struct ExportArgs {
    /// The policy file (a `phase` policy for `--table`).
    policy: PathBuf,
    /// Weight sets to sample around the cycle: a precomputed phase table.
    #[arg(long, value_name = "N", required_unless_present_any = ["weights", "activations"])]
    table: Option<usize>,
    /// How a phase between samples is served.
    #[arg(long, value_enum, default_value = "linear", requires = "table")]
    interp: InterpArg,
    /// How to store the weights (default: as the input does). f16 and i8 files are format
    /// version 4.
    #[arg(long, value_enum)]
    weights: Option<WeightsArg>,
    /// How the dense layers compute: i8 runs them in integers (needs --weights i8 and
    /// --calibrate-episodes; GRU layers keep f32 activations).
    #[arg(long, value_enum, default_value = "f32")]
    activations: ActivationsArg,
    /// Greedy episodes of the f32 policy whose layer inputs set the int8 activation ranges.
    #[arg(long, value_name = "N")]
    calibrate_episodes: Option<usize>,
    /// Seed of the calibration rollouts (keep it apart from the evaluation seed).
    #[arg(long, default_value_t = 2026)]
    calibrate_seed: u64,
    /// The hidden layers' int8 ranges: from this percentile of the values seen to its
    /// complement (100: the smallest and largest).
    #[arg(long, value_name = "P", default_value_t = 100.0)]
    calibrate_percentile: f64,
    /// Bits the network's f32 input is quantized to for the first integer layer: 8 (int8, as
    /// TFLite and CMSIS-NN take it; the default) or 16 (symmetric int16, finer; the layer's sums
    /// stay int32).
    #[arg(long, value_name = "BITS")]
    input_bits: Option<u8>,
    /// Correct each integer layer's biases for the mean shift its int8 weights give its
    /// outputs on the calibration inputs (`b - (Q(W) - W) mean(x)`).
    /// On by default.
    #[arg(long, value_enum)]
    bias_correction: Option<OnOff>,
    /// How the integer layers' weights are rounded to int8: by GPTQ's error feedback against
    /// the calibration inputs (the default), or each to its nearest step.
    #[arg(long, value_enum)]
    weight_rounding: Option<RoundingArg>,
    /// The task to calibrate on (default: the one the policy was trained on).
    #[arg(long, value_enum)]
    env: Option<EnvArg>,
    /// Freeway reward setting for the calibration (default 8:8,pi:0).
    #[arg(long)]
    setting: Option<String>,
    /// Flying with Wind: probability that the wind pushes (default 0.6).
    #[arg(long)]
    p_wind: Option<f32>,
    /// Flying with Wind: number of wind directions (default 8).
    #[arg(long)]
    directions: Option<u32>,
    /// Where to write the policy (atomically).
    #[arg(long)]
    out: PathBuf,
}

/// The integer export's checked settings: the calibration task and episodes, and the bits of
/// the quantized network input.
struct Calibrate {
    spec: EnvSpec,
    episodes: usize,
    input_bits: u8,
    bias_correction: bool,
    weight_rounding: RoundingArg,
}

impl ExportArgs {
    /// Validates the integer flags before any work: `None` for an f32-activation export.
    fn calibrate(&self, file: &PolicyFile<'_>) -> Result<Option<Calibrate>> {
        let calibration_flags = self.calibrate_episodes.is_some()
            || self.input_bits.is_some()
            || self.bias_correction.is_some()
            || self.weight_rounding.is_some()
            || self.env.is_some()
            || self.setting.is_some()
            || self.p_wind.is_some()
            || self.directions.is_some();
        if self.activations == ActivationsArg::F32 {
            if calibration_flags {
                return Err(Error::Usage(
                    "--calibrate-episodes, --input-bits, --bias-correction, --weight-rounding, \
                     --env, --setting, --p-wind and --directions calibrate an integer export: add \
                     --activations i8"
                        .into(),
                ));
            }
            return Ok(None);
        }
        if !matches!(self.weights, Some(WeightsArg::I8)) {
            return Err(Error::Usage(
                "--activations i8 needs --weights i8 (integer layers read int8 weights)".into(),
            ));
        }
        let episodes = match self.calibrate_episodes {
            Some(0) | None => {
                return Err(Error::Usage(
                    "--activations i8 needs --calibrate-episodes N (N at least 1)".into(),
                ));
            }
            Some(n) => n,
        };
        let spec = match self.env {
            Some(env) => EnvArgs {
                env,
                setting: self.setting.clone(),
                p_wind: self.p_wind,
                directions: self.directions,
            }
            .spec()?,
            None if self.setting.is_some()
                || self.p_wind.is_some()
                || self.directions.is_some() =>
            {
                return Err(Error::Usage(
                    "--setting, --p-wind and --directions need --env".into(),
                ));
            }
            None => {
                let trained = file.header().provenance.environment;
                EnvSpec::from_name(trained).map_err(|_| {
                    Error::Usage(format!(
                        "the policy was trained on {trained:?}, not a task phaserl has: give --env"
                    ))
                })?
            }
        };
        let input_bits = match self.input_bits {
            None | Some(8) => 8,
            Some(16) => 16,
            Some(b) => {
                return Err(Error::Usage(format!("--input-bits {b}: give 8 or 16")));
            }
        };
        Ok(Some(Calibrate {
            spec,
            episodes,
            input_bits,
            bias_correction: self.bias_correction != Some(OnOff::Off),
            weight_rounding: self.weight_rounding.unwrap_or(RoundingArg::Gptq),
        }))
    }
}

pub(super) fn export(a: ExportArgs) -> Result<()> {
    use phaserl_export::{Interpolation, WeightEncoding};
    check_output("--out", &a.out, &[&a.policy])?;
    let mut bytes = policy_file::read_policy(&a.policy)?;
    let interpolation = match a.interp {
        InterpArg::Nearest => Interpolation::Nearest,
        InterpArg::Linear => Interpolation::Linear,
    };
    if let Some(samples) = a.table {
        bytes = crate::files::phase_table::tabulate(&bytes, samples, interpolation)?;
    }
    let calibrate = a.calibrate(&PolicyFile::parse(&bytes)?)?;
    if let Some(Calibrate {
        spec,
        episodes,
        input_bits,
        bias_correction,
        weight_rounding,
    }) = &calibrate
    {
        use crate::experiments::calibrate;
        let mut cal = calibrate::calibrate(
            spec,
            &bytes,
            *episodes,
            a.calibrate_seed,
            a.calibrate_percentile,
        )?;
        let dense_first = matches!(
            PolicyFile::parse(&bytes)?.header().layers.first(),
            Some(phaserl_export::LayerSpec::Dense(_))
        );
        if dense_first {
            bytes = calibrate::balance_inputs(&bytes, &mut cal)?;
        }
        let mode = calibrate::integer_mode(&PolicyFile::parse(&bytes)?, &cal.ranges, *input_bits)?;
        let rounded = match weight_rounding {
            RoundingArg::Nearest => bytes.clone(),
            RoundingArg::Gptq => crate::experiments::weight_rounding::gptq(&bytes, &mode, &cal)?,
        };
        bytes = if *bias_correction {
            crate::experiments::weight_rounding::correct_biases(&bytes, &rounded, &mode, &cal)?
        } else {
            rounded
        };
        bytes = policy_file::reencode_integer(&bytes, &mode)?;
        outln!(
            "calibrated on {} over {} greedy episodes (seed {}, return {:.1} +- {:.1}):",
            spec.name(),
            cal.stats.episodes,
            a.calibrate_seed,
            cal.stats.ret.mean,
            cal.stats.ret.ci95
        );
        for (l, ((lo, hi), q)) in cal.ranges.iter().zip(&mode.inputs).enumerate() {
            match q {
                Some(q) => outln!(
                    "  layer {l} input in [{lo:.4}, {hi:.4}]: scale {:e}, zero point {}",
                    q.scale,
                    q.zero_point
                ),
                None => outln!("  layer {l} (GRU) input in [{lo:.4}, {hi:.4}]: f32 activations"),
            }
        }
    } else if let Some(w) = a.weights {
        let encoding = match w {
            WeightsArg::F32 => WeightEncoding::F32,
            WeightsArg::F16 => WeightEncoding::F16,
            WeightsArg::I8 => WeightEncoding::I8,
        };
        bytes = policy_file::reencode(&bytes, encoding)?;
    }
    let file = PolicyFile::parse(&bytes)?;
    policy_file::write_atomic(&a.out, &bytes)?;
    outln!(
        "wrote {} ({} bytes: {}, {} weight set{}, weights {}, activations {}, format version {})",
        a.out.display(),
        bytes.len(),
        file.header().variant.name(),
        file.header().variant.control_points(),
        if file.header().variant.control_points() == 1 {
            ""
        } else {
            "s"
        },
        file.encoding().name(),
        if file.integer().is_some() {
            "i8"
        } else {
            "f32"
        },
        file.version()
    );
    Ok(())
}
