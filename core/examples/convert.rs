//! Converts weights files into the firmware blob format (WTWB).
//!
//! `cargo run -p wtw-core --features std --example convert -- OUT.wtwb [PREFIX=]IN ...`
//!
//! Each input (safetensors, upstream TorchScript .jit/.pt, or a blob) is read; with `PREFIX=` its
//! tensor names get that prefix (e.g. `adaptation.=adaptation_module_latest.jit
//! body.=body_latest.jit` packs both WTW modules into one blob for `WtwPolicy::from_blob`).
use std::path::Path;
use wtw_core::weights::owned::OwnedTensors;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!("usage: convert OUT.wtwb [PREFIX=]IN ...");
        std::process::exit(2);
    }
    let mut all = OwnedTensors::default();
    for spec in &args[1..] {
        let (prefix, path) = spec.split_once('=').unwrap_or(("", spec));
        let t = OwnedTensors::from_file(Path::new(path)).unwrap_or_else(|e| {
            eprintln!("convert: {e}");
            std::process::exit(1)
        });
        for x in &t.tensors {
            eprintln!("  {prefix}{} {}", x.name, x.shape);
        }
        all.extend(t.prefixed(prefix));
    }
    let blob = all.to_blob().unwrap_or_else(|e| {
        eprintln!("convert: {e}");
        std::process::exit(1)
    });
    std::fs::write(&args[0], &blob).unwrap_or_else(|e| {
        eprintln!("convert: {}: {e}", args[0]);
        std::process::exit(1)
    });
    eprintln!(
        "wrote {} ({} bytes, {} tensors)",
        args[0],
        blob.len(),
        all.tensors.len()
    );
}
