//! `phaserl import-onnx`: a feed-forward ONNX graph as a plain policy file.

use std::path::PathBuf;

use phaserl_export::Head;

use crate::Result;
use crate::cli::args::HeadArg;
use crate::cli::output::{check_output, report_import};
use crate::files::policy_file;

#[derive(clap::Args, Debug)]
pub(super) struct ImportOnnxArgs {
    /// The ONNX model: a chain of Gemm (or MatMul + Add) layers with Relu, Tanh, Sigmoid or
    /// Identity between them and an optional Sub/Div normalisation of its input.
    pub(super) model: PathBuf,
    /// What the outputs mean (default: actor if the graph ends in Tanh, q otherwise).
    #[arg(long, value_enum)]
    pub(super) head: Option<HeadArg>,
    /// An actor's lower action bound: one value for every dimension, or one per dimension
    /// (comma-separated); default -1.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(super) action_low: Vec<f32>,
    /// An actor's upper action bound, as --action-low; default 1.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(super) action_high: Vec<f32>,
    /// Where to write the policy.
    #[arg(long)]
    pub(super) out: PathBuf,
}

pub(super) fn import_onnx(a: ImportOnnxArgs) -> Result<()> {
    check_output("--out", &a.out, &[&a.model])?;
    let head = a.head.map(|h| match h {
        HeadArg::Q => Head::QValues,
        HeadArg::Actor => Head::Actor,
    });
    let mlp = crate::import::from_onnx(&a.model, head, &a.action_low, &a.action_high)?;
    let bytes = mlp.encode()?;
    policy_file::write_atomic(&a.out, &bytes)?;
    report_import(&a.model, &mlp, &a.out, bytes.len());
    Ok(())
}
