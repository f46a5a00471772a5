//! The guides in `docs/` are tested as they are written, and every link between the project's
//! documents resolves. The convention, also written at the top of `docs/README.md`:
//!
//! - A ` ```sh ` block in `docs/*.md` is run. Each guide gets a fresh temporary folder (removed
//!   when the test ends, pass or fail) holding a copy of `tests/data/`; the guide's `sh` blocks
//!   run there in order, so a block may use files an earlier block of the same guide made. Each
//!   line (a line ending in `\` joined with the next; blank and comment lines skipped) goes
//!   through `sh -c`, with `phaserl` in a command's place (the line's start, or after `!`, `|`,
//!   `&&`, `||`, `;` or `$(`) replaced by the binary cargo built beside this test, and must exit
//!   0.
//! - A ` ```sh no-run ` block is not run; it must hold at least one command that takes minutes,
//!   downloads, or needs Python, a C compiler, QEMU, root, another toolchain or a cluster
//!   ([`SLOW_PHASERL`], [`SLOW_PROGRAMS`]), so that a block of quick commands (`init`,
//!   `inspect`, `act`, `export`, `footprint`, `replay`, `rollout`) cannot hide behind the mark.
//! - Any other shell fence (`bash`, `console`, `sh` with another word, ...) fails, and so does a
//!   `text` or unlabelled block holding a `phaserl` command line.
//! - The ` ```rust ` block of `docs/runtime.md` equals, line for line, the code between
//!   `// docs:start` and `// docs:end` in `examples/no_std_consumer/src/lib.rs` (which
//!   `tests/it/no_std_build.rs` builds).
//! - Every relative link, `[text](path)` or `[text](path#anchor)` (and `[label]: path`), in
//!   `README.md`, `docs/*.md`, `results/*.md`, `export/FORMAT.md`, `export/README.md` and
//!   `runtime/README.md` names an existing file and, with an anchor, a heading of the target
//!   (GitHub's slugs: lowercase, punctuation but `-` and `_` dropped, each space a `-`, a
//!   repeated heading's slug suffixed `-1`, `-2`, ...). Links inside code are not links; a
//!   target that is a bare Rust path (`Workspace`, `replay()`, `mod@replay`, in the crates'
//!   READMEs that rustdoc reads) is an intra-doc link, left to `cargo doc`.
//!
//! The README's own tour is run by `readme.rs`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `phaserl` subcommands that take minutes or need a trained run.
const SLOW_PHASERL: &[&str] = &["train", "eval", "reproduce", "bench", "demo", "plot"];

/// Programs a test does not run: builds, installs, Python, C, QEMU, firmware, cluster engines.
const SLOW_PROGRAMS: &[&str] = &[
    "cargo",
    "pip",
    "python",
    "python3",
    "pytest",
    "cc",
    "apt-get",
    "qemu-system-arm",
    "firmware/run.sh",
    "firmware/budgets.sh",
    "parallel",
    "sbatch",
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .expect("the repository root")
}

/// A path relative to the root, for messages.
fn shown(path: &Path) -> String {
    let root = root();
    path.strip_prefix(&root)
        .unwrap_or(path)
        .display()
        .to_string()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", shown(path)))
}

/// A fenced code block: its info string, the line of its opening fence (1-based) and its
/// lines.
struct Block {
    info: String,
    line: usize,
    lines: Vec<String>,
}

/// The fenced blocks of a Markdown text, and for every line whether it is inside one (fences
/// included).
fn fences(text: &str) -> (Vec<Block>, Vec<bool>) {
    let mut blocks = Vec::new();
    let mut in_code = Vec::new();
    let mut open: Option<(String, Block)> = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let fence: String = t.chars().take_while(|&c| c == '`' || c == '~').collect();
        let is_fence = fence.len() >= 3 && fence.chars().all(|c| c == fence.as_bytes()[0] as char);
        match open.take() {
            None if is_fence && line.len() - t.len() < 4 => {
                let block = Block {
                    info: t[fence.len()..].trim().to_string(),
                    line: i + 1,
                    lines: Vec::new(),
                };
                open = Some((fence, block));
                in_code.push(true);
            }
            None => in_code.push(false),
            Some((marker, block))
                if is_fence && t.starts_with(&marker) && t[fence.len()..].trim().is_empty() =>
            {
                blocks.push(block);
                in_code.push(true);
            }
            Some((marker, mut block)) => {
                block.lines.push(line.to_string());
                open = Some((marker, block));
                in_code.push(true);
            }
        }
    }
    if let Some((_, block)) = open {
        blocks.push(block);
    }
    (blocks, in_code)
}

/// A line with its inline code spans blanked out (they hold no links).
fn without_code_spans(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut rest = line;
    while let Some(start) = rest.find('`') {
        out.push_str(&rest[..start]);
        let ticks = rest[start..].chars().take_while(|&c| c == '`').count();
        let marker = &rest[start..start + ticks];
        match rest[start + ticks..].find(marker) {
            Some(end) => {
                out.push(' ');
                rest = &rest[start + ticks + end + ticks..];
            }
            None => {
                out.push_str(&rest[start..]);
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

/// GitHub's anchor for a heading's text.
fn slug(heading: &str) -> String {
    // Links keep their text, code spans their content.
    let mut text = String::new();
    let mut rest = heading;
    while let Some(open) = rest.find('[') {
        let Some(mid) = rest[open..].find("](") else {
            break;
        };
        let Some(close) = rest[open + mid..].find(')') else {
            break;
        };
        text.push_str(&rest[..open]);
        text.push_str(&rest[open + 1..open + mid]);
        rest = &rest[open + mid + close + 1..];
    }
    text.push_str(rest);
    text.trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .collect()
}

/// Every anchor a Markdown file offers: its headings' slugs (repeats suffixed as GitHub does)
/// and any `id` or `name` of an HTML tag.
fn anchors(text: &str) -> Vec<String> {
    let (_, in_code) = fences(text);
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = Vec::new();
    for (line, code) in text.lines().zip(in_code) {
        if code {
            continue;
        }
        let t = line.trim_start();
        let hashes = t.chars().take_while(|&c| c == '#').count();
        if (1..=6).contains(&hashes) && t[hashes..].starts_with(' ') {
            let base = slug(t[hashes..].trim().trim_end_matches('#'));
            let n = seen.entry(base.clone()).or_insert(0);
            out.push(if *n == 0 {
                base.clone()
            } else {
                format!("{base}-{n}")
            });
            *n += 1;
        }
        for attr in ["id=\"", "name=\""] {
            for (at, _) in line.match_indices(attr) {
                if let Some(end) = line[at + attr.len()..].find('"') {
                    out.push(line[at + attr.len()..at + attr.len() + end].to_string());
                }
            }
        }
    }
    out
}

/// The link targets of a Markdown text, with their 1-based lines: inline links and images
/// (`[text](target)`, `![alt](target)`) and reference definitions (`[label]: target`), outside
/// code.
fn links(text: &str) -> Vec<(usize, String)> {
    let (_, in_code) = fences(text);
    let mut out = Vec::new();
    for (i, (line, code)) in text.lines().zip(in_code).enumerate() {
        if code {
            continue;
        }
        let line = without_code_spans(line);
        let t = line.trim_start();
        if t.starts_with('[')
            && let Some(end) = t.find("]:")
            && let Some(target) = t[end + 2..].split_whitespace().next()
        {
            out.push((i + 1, target.to_string()));
            continue;
        }
        for (at, _) in line.match_indices("](") {
            // Up to the parenthesis that closes this one (rustdoc's `f()` targets nest).
            let rest = &line[at + 2..];
            let mut depth = 1;
            let Some(end) = rest.find(|c| {
                depth += match c {
                    '(' => 1,
                    ')' => -1,
                    _ => 0,
                };
                depth == 0
            }) else {
                continue;
            };
            let inner = rest[..end].trim();
            let target = if let Some(angled) = inner.strip_prefix('<') {
                angled.split('>').next().unwrap_or("")
            } else {
                inner.split_whitespace().next().unwrap_or("")
            };
            out.push((i + 1, target.to_string()));
        }
    }
    out
}

/// The documents whose links are checked.
fn documents() -> Vec<PathBuf> {
    let root = root();
    let mut docs = vec![root.join("README.md")];
    for folder in ["docs", "results"] {
        let mut found: Vec<PathBuf> = std::fs::read_dir(root.join(folder))
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "md"))
            .collect();
        found.sort();
        docs.extend(found);
    }
    for file in ["export/FORMAT.md", "export/README.md", "runtime/README.md"] {
        docs.push(root.join(file));
    }
    docs.retain(|p| p.is_file());
    docs
}

/// What is wrong with one link from `from`, if anything.
fn check_link(
    from: &Path,
    target: &str,
    cache: &mut BTreeMap<PathBuf, Vec<String>>,
) -> Option<String> {
    if target.is_empty() {
        return Some("an empty target".into());
    }
    if target.contains("://") || target.starts_with("mailto:") {
        return None;
    }
    let is_rust_path = !target.contains(['/', '.', '#'])
        && target
            .chars()
            .all(|c| c.is_alphanumeric() || "_:<>!@()".contains(c));
    if is_rust_path {
        return None;
    }
    let (path, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a)),
        None => (target, None),
    };
    let file = if path.is_empty() {
        from.to_path_buf()
    } else {
        from.parent().unwrap().join(path)
    };
    if !file.exists() {
        return Some(format!("{} does not exist", shown(&file)));
    }
    let anchor = anchor?;
    if file.is_dir() || file.extension().is_none_or(|x| x != "md") {
        return Some(format!(
            "#{anchor} points into {}, which has no headings",
            shown(&file)
        ));
    }
    let offered = cache
        .entry(file.clone())
        .or_insert_with(|| anchors(&read(&file)));
    if offered.iter().any(|a| a == anchor) {
        None
    } else {
        Some(format!(
            "{} has no heading with the anchor #{anchor} (it has: {})",
            shown(&file),
            offered.join(", ")
        ))
    }
}

#[test]
fn every_link_between_the_documents_resolves() {
    let docs = documents();
    assert!(docs.len() >= 10, "only {} documents found", docs.len());
    let mut cache = BTreeMap::new();
    let mut broken = Vec::new();
    let mut checked = 0;
    for doc in &docs {
        for (line, target) in links(&read(doc)) {
            checked += 1;
            if let Some(why) = check_link(doc, &target, &mut cache) {
                broken.push(format!("{}:{line}: link ({target}): {why}", shown(doc)));
            }
        }
    }
    assert!(checked > 50, "only {checked} links found");
    assert!(
        broken.is_empty(),
        "{} broken links:\n{}",
        broken.len(),
        broken.join("\n")
    );
}

#[test]
fn the_link_checker_catches_what_it_should() {
    assert_eq!(
        slug("Using the runtime from a `no_std` program"),
        "using-the-runtime-from-a-no_std-program"
    );
    assert_eq!(slug("16- and 8-bit weights"), "16--and-8-bit-weights");
    assert_eq!(
        slug("Episode logs (log version 1)"),
        "episode-logs-log-version-1"
    );
    assert_eq!(slug("See [FORMAT](export/FORMAT.md) now"), "see-format-now");
    let text = "# A\n## A\n```sh\n# not a heading\n```\n[x](b.md#a-1) `[y](nowhere.md)`\n";
    assert_eq!(anchors(text), ["a", "a-1"]);
    assert_eq!(links(text), [(6, "b.md#a-1".to_string())]);
    let readme = root().join("README.md");
    let mut cache = BTreeMap::new();
    assert!(check_link(&readme, "docs/README.md", &mut cache).is_none());
    assert!(check_link(&readme, "#citation", &mut cache).is_none());
    let missing = check_link(&readme, "docs/no-such-guide.md", &mut cache).unwrap();
    assert!(missing.contains("does not exist"), "{missing}");
    let anchor = check_link(&readme, "docs/README.md#no-such-heading", &mut cache).unwrap();
    assert!(anchor.contains("no heading"), "{anchor}");
    assert!(check_link(&readme, "Workspace", &mut cache).is_none());
    assert!(check_link(&readme, "mod@replay", &mut cache).is_none());
    assert_eq!(
        links("[`replay()`](replay()) and [b](b.md)"),
        [(1, "replay()".to_string()), (1, "b.md".to_string())]
    );
}

/// The guides, in name order.
fn guides() -> Vec<PathBuf> {
    let mut guides: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("docs/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    guides.sort();
    guides
}

/// A block's commands: lines ending in `\` joined with the next, blank and comment lines left
/// out; each with its 1-based line in the guide.
fn commands(block: &Block) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut pending: Option<(usize, String)> = None;
    for (i, line) in block.lines.iter().enumerate() {
        let number = block.line + 1 + i;
        let (start, mut text) = pending.take().unwrap_or((number, String::new()));
        if text.is_empty() && (line.trim().is_empty() || line.trim_start().starts_with('#')) {
            continue;
        }
        match line.strip_suffix('\\') {
            Some(head) => {
                text.push_str(head);
                text.push(' ');
                pending = Some((start, text));
            }
            None => {
                text.push_str(line);
                out.push((start, text));
            }
        }
    }
    out.extend(pending);
    out
}

/// Where a command may start: after these (and at the line's start).
const SEPARATORS: &[&str] = &["&&", "||", "$(", "|", ";", "!"];

/// The line's simple commands, each as its words (leading `VAR=value` assignments dropped).
fn simple_commands(line: &str) -> Vec<Vec<String>> {
    let mut parts = vec![line.to_string()];
    for sep in SEPARATORS {
        parts = parts
            .iter()
            .flat_map(|p| p.split(sep).map(str::to_string))
            .collect();
    }
    parts
        .iter()
        .map(|p| {
            p.split_whitespace()
                .skip_while(|w| {
                    w.split_once('=')
                        .is_some_and(|(name, _)| !name.is_empty() && !name.starts_with('-'))
                })
                .map(str::to_string)
                .collect::<Vec<_>>()
        })
        .filter(|words| !words.is_empty())
        .collect()
}

/// Whether a command is one a test does not run.
fn is_slow(words: &[String]) -> bool {
    let program = words[0].as_str();
    let next = words.get(1).map(String::as_str);
    match program {
        "phaserl" => next.is_some_and(|sub| SLOW_PHASERL.contains(&sub)),
        "sh" => next == Some("tests/data/make.sh"),
        _ => SLOW_PROGRAMS.contains(&program),
    }
}

/// `line` with every `phaserl` that stands as a command replaced by `bin` (quoted).
fn substitute(line: &str, bin: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(at) = rest.find("phaserl") {
        let before = out.clone() + &rest[..at];
        let prefix = before.trim_end();
        let after = &rest[at + "phaserl".len()..];
        let is_command = (prefix.is_empty() || SEPARATORS.iter().any(|s| prefix.ends_with(s)))
            && (after.is_empty() || after.starts_with(' '));
        out.push_str(&rest[..at]);
        if is_command {
            out.push('\'');
            out.push_str(bin);
            out.push('\'');
        } else {
            out.push_str("phaserl");
        }
        rest = after;
    }
    out.push_str(rest);
    out
}

#[test]
fn the_command_substitution_finds_commands_only() {
    assert_eq!(
        substitute("phaserl init --out p.phrl", "B"),
        "'B' init --out p.phrl"
    );
    assert_eq!(
        substitute("printf 'a' | phaserl act r.phrl --obs-file -", "B"),
        "printf 'a' | 'B' act r.phrl --obs-file -"
    );
    assert_eq!(substitute("! phaserl replay x", "B"), "! 'B' replay x");
    assert_eq!(
        substitute("cat runs/phaserl_x.log phaserl_runtime", "B"),
        "cat runs/phaserl_x.log phaserl_runtime"
    );
    let slow = |l: &str| simple_commands(l).iter().any(|w| is_slow(w));
    assert!(slow(
        "RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 cargo +nightly build"
    ));
    assert!(slow("one=$(sbatch --parsable --array=1-3 --wrap 'x')"));
    assert!(slow("phaserl reproduce table1 --plan > plan.txt"));
    assert!(!slow("phaserl inspect p.phrl --json"));
    assert!(!slow("phaserl export p.phrl --weights i8 --out q.phrl"));
}

/// Removes a folder when dropped, so a failing guide leaves nothing behind.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn the_guides_command_blocks_run_as_written() {
    let root = root();
    let bin = env!("CARGO_BIN_EXE_phaserl");
    let mut problems = Vec::new();
    let mut ran = 0;
    let mut not_run = 0;
    for guide in guides() {
        let name = shown(&guide);
        let (blocks, _) = fences(&read(&guide));
        let mut dir: Option<TempDir> = None;
        for block in &blocks {
            let shell = block.info.split_whitespace().next().unwrap_or("");
            match block.info.as_str() {
                "sh" => {
                    let dir = dir.get_or_insert_with(|| {
                        let stem = guide.file_stem().unwrap().to_string_lossy().into_owned();
                        let d = std::env::temp_dir()
                            .join(format!("phaserl-docs-{}-{stem}", std::process::id()));
                        let _ = std::fs::remove_dir_all(&d);
                        copy_tree(&root.join("tests/data"), &d.join("tests/data"));
                        TempDir(d)
                    });
                    for (line, command) in commands(block) {
                        ran += 1;
                        let out = Command::new("sh")
                            .arg("-c")
                            .arg(substitute(&command, bin))
                            .current_dir(&dir.0)
                            .output()
                            .unwrap();
                        if !out.status.success() {
                            problems.push(format!(
                                "{name}:{line}: `{command}` failed ({}):\n{}{}",
                                out.status,
                                String::from_utf8_lossy(&out.stdout),
                                String::from_utf8_lossy(&out.stderr)
                            ));
                        }
                    }
                }
                "sh no-run" => {
                    not_run += 1;
                    let slow = commands(block)
                        .iter()
                        .flat_map(|(_, c)| simple_commands(c))
                        .any(|words| is_slow(&words));
                    if !slow {
                        problems.push(format!(
                            "{name}:{}: a `sh no-run` block with no command that takes minutes or \
                             needs what a test lacks (phaserl {}; {}): make it a `sh` block, \
                             which the test runs",
                            block.line,
                            SLOW_PHASERL.join(", "),
                            SLOW_PROGRAMS.join(", ")
                        ));
                    }
                }
                _ if matches!(
                    shell,
                    "sh" | "bash" | "shell" | "console" | "zsh" | "shell-session"
                ) =>
                {
                    problems.push(format!(
                        "{name}:{}: a ```{} block: shell blocks are ```sh (run by this test) or \
                         ```sh no-run (docs/README.md says which)",
                        block.line, block.info
                    ));
                }
                "" | "text" => {
                    if let Some(l) = block.lines.iter().find(|l| {
                        let t = l.trim_start();
                        t.starts_with("phaserl ") || t.starts_with("$ ")
                    }) {
                        problems.push(format!(
                            "{name}:{}: a command line in a ```{} block (`{}`): commands go in \
                             ```sh blocks",
                            block.line,
                            block.info,
                            l.trim()
                        ));
                    }
                }
                _ => {}
            }
        }
    }
    assert!(
        problems.is_empty(),
        "{} problems in docs/:\n{}",
        problems.len(),
        problems.join("\n")
    );
    assert!(ran >= 10, "only {ran} lines of docs/ ran");
    assert!(not_run >= 5, "only {not_run} no-run blocks seen");
}

#[test]
fn the_no_std_example_in_the_runtime_guide_is_the_example() {
    let root = root();
    let source_path = root.join("examples/no_std_consumer/src/lib.rs");
    let source = read(&source_path);
    let lines: Vec<&str> = source.lines().collect();
    let marker = |m: &str| {
        let found: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].trim() == m).collect();
        assert_eq!(
            found.len(),
            1,
            "{} must hold exactly one `{m}` line",
            shown(&source_path)
        );
        found[0]
    };
    let (start, end) = (marker("// docs:start"), marker("// docs:end"));
    assert!(start < end, "`// docs:start` comes after `// docs:end`");
    let expected = &lines[start + 1..end];
    let guide_path = root.join("docs/runtime.md");
    let (blocks, _) = fences(&read(&guide_path));
    let rust: Vec<&Block> = blocks
        .iter()
        .filter(|b| b.info.starts_with("rust"))
        .collect();
    assert_eq!(
        rust.len(),
        1,
        "docs/runtime.md must hold exactly one rust block"
    );
    let block = rust[0];
    if block.lines != expected {
        let at = block
            .lines
            .iter()
            .zip(expected)
            .position(|(a, b)| a != b)
            .unwrap_or(block.lines.len().min(expected.len()));
        panic!(
            "docs/runtime.md:{}: the rust block is not the code between `// docs:start` and \
             `// docs:end` in examples/no_std_consumer/src/lib.rs; first difference at the \
             block's line {}:\n  guide:   {:?}\n  example: {:?}\nThe block should read:\n```rust\n{}\n```",
            block.line,
            at + 1,
            block.lines.get(at),
            expected.get(at),
            expected.join("\n")
        );
    }
}

/// Copies the folder `from` with everything under it to `to`.
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}
