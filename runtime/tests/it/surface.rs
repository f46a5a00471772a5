//! The crate's root is the firmware API and nothing more, and `runtime/README.md` names the
//! same: every name the root exports is in the README's "A small surface" item, and every name
//! that item links to is the root's (or a path below one of its names).

use std::collections::BTreeSet;

/// The names `src/lib.rs` makes public at the root: `pub use` items and `pub mod`s.
fn root_names() -> BTreeSet<String> {
    let lib = include_str!("../../src/lib.rs");
    let mut names = BTreeSet::new();
    let mut statement = String::new();
    let top_level = |l: &&str| !l.is_empty() && !l.starts_with([' ', '/', '#', '}']);
    for line in lib.lines().filter(top_level) {
        statement.push_str(line);
        statement.push(' ');
        if !(line.ends_with(';') || line.ends_with('{')) {
            continue;
        }
        let s = std::mem::take(&mut statement);
        if let Some(rest) = s.strip_prefix("pub mod ") {
            names.insert(rest.trim_end_matches(['{', ';', ' ']).to_string());
        } else if let Some(rest) = s.strip_prefix("pub use ") {
            let items = match rest.split_once('{') {
                Some((_, group)) => group.split('}').next().unwrap_or("").to_string(),
                None => rest.rsplit("::").next().unwrap_or("").to_string(),
            };
            for item in items.split(',') {
                let item = item.trim().trim_end_matches(';').trim();
                let name = item.rsplit(" as ").next().unwrap_or(item);
                if !name.is_empty() {
                    names.insert(name.to_string());
                }
            }
        }
    }
    names
}

/// The link targets of the README's "A small surface" item: `[`x`]` and `[..](x)` forms,
/// reduced to their first path segment.
fn readme_names() -> BTreeSet<String> {
    let readme = include_str!("../../README.md");
    let item = readme
        .split("- **A small surface.**")
        .nth(1)
        .and_then(|rest| rest.split("\n- **").next())
        .expect("the README's small-surface item");
    let mut names = BTreeSet::new();
    for part in item.split("[`").skip(1) {
        let Some((code, after)) = part.split_once("`]") else {
            continue;
        };
        // `[`text`](target)` links to its target; `[`Name`]` to itself.
        let target = match after.strip_prefix('(') {
            Some(t) => t.split(')').next().unwrap_or(""),
            None => code,
        };
        let target = target.trim_start_matches("mod@");
        let first = target.split("::").next().unwrap_or("");
        let first = first.split(['(', '<']).next().unwrap_or("");
        names.insert(first.to_string());
    }
    names
}

#[test]
fn the_root_is_small_and_the_readme_lists_it() {
    let root = root_names();
    // The firmware API (policy, decision, action, the buffers, recurrent state, estimator,
    // observation, replay, error, result) and the three modules for the rest, `math`,
    // `format` and `probe`.
    assert!(
        root.len() <= 15,
        "the root exports {} names: {root:?}",
        root.len()
    );
    for must in ["Policy", "Workspace", "Error", "math", "format", "replay"] {
        assert!(
            root.contains(must),
            "{must} missing from the root: {root:?}"
        );
    }
    let readme = readme_names();
    assert_eq!(
        readme, root,
        "runtime/README.md's small surface (left) and the root (right) differ"
    );
}
