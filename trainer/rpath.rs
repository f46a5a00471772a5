// MuJoCo is a shared library outside the system's search path (tools/provision-mujoco puts it
// in target/mujoco/lib): record its folder in every binary and test as an rpath, so `cargo run`
// and `cargo test` find it without LD_LIBRARY_PATH. The root build.rs and trainer/build.rs both include this file.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
