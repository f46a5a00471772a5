//! The runtime builds into a `#![no_std]` static library with no allocator and
//! `panic = "abort"` (`examples/no_std_consumer`), and that library has no allocator symbols.

use std::path::Path;
use std::process::Command;

#[test]
fn runtime_builds_for_a_no_std_no_alloc_consumer() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let target_dir = root.join("target").join("no_std_consumer");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["build", "--release", "--manifest-path"])
        .arg(root.join("examples/no_std_consumer/Cargo.toml"))
        .arg("--target-dir")
        .arg(&target_dir)
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "no_std build failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lib = target_dir.join("release/libno_std_consumer.a");
    assert!(lib.exists(), "{} missing", lib.display());
    // An allocator would show up as references to the global allocator shims. Without `nm`
    // the check cannot be made, and a check that is skipped is no check: it fails.
    let nm = Command::new("nm")
        .arg("-u")
        .arg(&lib)
        .output()
        .expect("nm (GNU binutils) runs: install binutils to check the no_std build");
    assert!(nm.status.success(), "nm -u failed on {}", lib.display());
    let undefined = String::from_utf8_lossy(&nm.stdout);
    assert!(
        !undefined.contains("__rust_alloc"),
        "the no_std library needs an allocator"
    );
    assert!(!undefined.contains("__rust_no_alloc_shim_is_unstable"));
}
