//! `phaserl export`: a phase table, or 16- and 8-bit weights.

use std::path::PathBuf;

use clap::ValueEnum;
use phaserl_export::PolicyFile;

use crate::cli::output::check_output;
use crate::{Result, files::policy_file};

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

#[derive(clap::Args, Debug)]
pub(super) struct ExportArgs {
    /// The policy file (a `phase` policy for `--table`).
    policy: PathBuf,
    /// Weight sets to sample around the cycle: a precomputed phase table.
    #[arg(long, value_name = "N", required_unless_present = "weights")]
    table: Option<usize>,
    /// How a phase between samples is served.
    #[arg(long, value_enum, default_value = "linear", requires = "table")]
    interp: InterpArg,
    /// How to store the weights (default: as the input does). f16 and i8 files are format
    /// version 4.
    #[arg(long, value_enum)]
    weights: Option<WeightsArg>,
    /// Where to write the table policy (atomically).
    #[arg(long)]
    out: PathBuf,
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
    if let Some(w) = a.weights {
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
        "wrote {} ({} bytes: {}, {} weight set{}, weights {}, format version {})",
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
        file.version()
    );
    Ok(())
}
