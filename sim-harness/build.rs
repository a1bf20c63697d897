//! Adds an rpath to the MuJoCo library that `scripts/setup-mujoco.sh` installs, so `wtw-sim` and
//! its tests run without LD_LIBRARY_PATH. Linking itself is mujoco-rs's job
//! (`MUJOCO_DYNAMIC_LINK_DIR`, set in `.cargo/config.toml`).

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let manifest =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into()));
    let lib_dir = manifest.join("..").join(".mujoco").join("mujoco");
    let lib_dir = lib_dir.canonicalize().unwrap_or(lib_dir);
    if !lib_dir.join("libmujoco.so.3.17.0").exists() {
        println!(
            "cargo:warning=MuJoCo 3.17.0 not found in {}: run scripts/setup-mujoco.sh first",
            lib_dir.display()
        );
    }
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
}
