//! Where command output goes and what an output must be before a command writes it: standard
//! output that ends quietly on a closed pipe, and outputs checked before the work.

use crate::{Error, Result};

/// Checks, before any work, that the file `flag` names can be written (its folder exists and
/// takes a new file) and is none of `inputs` (which it would overwrite).
pub(super) fn check_output(
    flag: &str,
    out: &std::path::Path,
    inputs: &[&std::path::Path],
) -> Result<()> {
    if let Ok(target) = out.canonicalize()
        && inputs
            .iter()
            .any(|i| i.canonicalize().is_ok_and(|i| i == target))
    {
        return Err(Error::Usage(format!(
            "{flag} {} is a file this command reads: it would be overwritten",
            out.display()
        )));
    }
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    let probe = dir.join(format!(".phaserl-probe-{}", std::process::id()));
    std::fs::File::create(&probe).map_err(|source| Error::Io {
        path: format!("{flag} {}", out.display()),
        source,
    })?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Writes command output to standard output. A reader that has gone away (a closed pipe, as
/// with `| head`) ends the program at once, quietly and successfully, as Unix tools do; any
/// other write error ends it with one line and status 1.
pub fn write_out(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    if let Err(e) = std::io::stdout().lock().write_fmt(args) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: stdout: {e}");
        std::process::exit(1);
    }
}

/// The one summary `import-onnx` and `import-sb3` print of what they wrote.
pub(super) fn report_import(
    model: &std::path::Path,
    mlp: &crate::import::ImportedMlp,
    out: &std::path::Path,
    len: usize,
) {
    let mut widths = vec![mlp.observation_dim().to_string()];
    widths.extend(mlp.layers.iter().map(|l| l.outputs.to_string()));
    let activations: Vec<&str> = mlp.layers.iter().map(|l| l.activation.name()).collect();
    let head = match &mlp.bounds {
        Some(b) => format!("actor, bounds low {:?} high {:?}", b.low, b.high),
        None => "Q-values, greedy".into(),
    };
    outln!(
        "imported {} ({}): {} ({}), {head}, input normalisation: {}",
        model.display(),
        mlp.source,
        widths.join("-"),
        activations.join(", "),
        if mlp.norm.is_some() { "yes" } else { "none" }
    );
    outln!("wrote {} ({len} bytes, f32 weights)", out.display());
}
