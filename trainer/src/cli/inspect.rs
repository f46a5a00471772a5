//! `phaserl inspect`: a policy file summarised, or everything as JSON.

use std::path::PathBuf;

use phaserl_export::{PolicyFile, Variant};

use crate::{Result, files::policy_file};

#[derive(clap::Args, Debug)]
pub(super) struct InspectArgs {
    /// The policy file.
    policy: PathBuf,
    /// Print everything, weights included, as one JSON object.
    #[arg(long)]
    json: bool,
}

/// `s` with its control characters escaped (`\n`, `\u{1b}`, ...): a file's strings must not
/// move the cursor or recolour a terminal.
fn printable(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

pub(super) fn inspect(a: InspectArgs) -> Result<()> {
    let bytes = policy_file::read_policy(&a.policy)?;
    let file = PolicyFile::parse(&bytes)?;
    let h = file.header();
    let k = h.variant.control_points();
    if !a.json {
        outln!(
            "{}: phaserl policy, format version {}",
            a.policy.display(),
            file.version()
        );
        outln!("  {} bytes, CRC-32 {:#010x}", bytes.len(), file.checksum());
        let sets = if matches!(h.variant, Variant::Table { .. }) {
            "precomputed weight set"
        } else {
            "control point"
        };
        outln!(
            "  variant {} with {} {sets}{}",
            h.variant.name(),
            k,
            if k == 1 { "" } else { "s" }
        );
        outln!(
            "  head {}, observation {} values{}",
            crate::files::describe::head_name(h.head),
            h.observation_dim,
            if h.observation_norm {
                " (normalised)"
            } else {
                ""
            }
        );
        let widths: Vec<String> = std::iter::once(h.network_inputs().to_string())
            .chain(
                h.layers
                    .iter()
                    .map(|l| format!("{} {}", l.outputs(), crate::files::describe::layer_name(l))),
            )
            .collect();
        outln!("  layers {}", widths.join(" -> "));
        outln!(
            "  parameters {}, weights stored as {}",
            file.layout().parameters(),
            file.encoding().name()
        );
        if let Some(mode) = file.integer() {
            outln!("  integer execution (int8 activations, int32 accumulators):");
            for (l, q) in mode.inputs.iter().enumerate() {
                let last = mode.output(l).is_none();
                match q {
                    Some(q) => outln!(
                        "    layer {l}: int{} input (scale {:e}, zero point {}), {}",
                        if l == 0 || mode.input(l - 1).is_none() {
                            mode.input_bits
                        } else {
                            8
                        },
                        q.scale,
                        q.zero_point,
                        if last {
                            "dequantized to f32 at its output"
                        } else {
                            "requantized into the next layer"
                        }
                    ),
                    None => outln!(
                        "    layer {l}: f32 activations (GRU layers keep them; i8 weights widened)"
                    ),
                }
            }
        }
        if let Some(e) = &h.estimator {
            outln!(
                "  phase estimator: height obs[{}], velocity obs[{}], {} phases, thresholds {} .. {}",
                e.height_index,
                e.velocity_index,
                e.phases,
                e.low,
                e.high
            );
        }
        let p = &h.provenance;
        outln!(
            "  provenance: env {}, algorithm {}, seed {}, {} training steps, trainer {}",
            printable(p.environment),
            printable(p.algorithm),
            p.seed,
            p.training_steps,
            printable(p.trainer_version)
        );
        return Ok(());
    }
    outln!("{}", crate::files::describe::json(&bytes)?);
    Ok(())
}
