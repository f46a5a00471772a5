//! `phaserl footprint`: what a policy costs a device, measured on this host.

use std::path::PathBuf;

use crate::{Result, files::policy_file};

#[derive(clap::Args, Debug)]
pub(super) struct FootprintArgs {
    /// The policy file.
    policy: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub(super) fn footprint(a: FootprintArgs) -> Result<()> {
    let bytes = policy_file::read_policy(&a.policy)?;
    let f = crate::files::footprint::of(&bytes)?;
    if a.json {
        outln!("{}", serde_json::to_string(&f)?);
        return Ok(());
    }
    outln!("{}:", a.policy.display());
    outln!(
        "  flash  {:>9} bytes  (the policy file, read in place; {} of them weights and constants)",
        f.flash_bytes,
        f.payload_bytes
    );
    outln!(
        "  RAM    {:>9} bytes  = Workspace<{}> {} + RecurrentState {} + estimator {}",
        f.ram_bytes,
        f.workspace_values,
        f.workspace_bytes,
        f.recurrent_state_bytes,
        f.estimator_state_bytes
    );
    outln!(
        "  stack  {:>9} bytes  (deepest use by one step, measured by stack painting on this build: {})",
        f.stack_bytes,
        std::env::consts::ARCH
    );
    outln!(
        "  All three are measured on this host ({}), weights stored as {}. For a Cortex-M core \
         (flash with the runtime's code, stack and instructions on the emulated core), see the \
         firmware table in docs/firmware.md and firmware/budgets.sh.",
        f.measured_on,
        f.weights
    );
    Ok(())
}
