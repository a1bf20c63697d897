//! The Python WTWB tools (`scripts/wtwb.py` and the scripts on it) against the core's Rust
//! reader: what they write must load, and hold what they say. The reader and writer share no
//! code with the Rust side, so this is a check of both.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use wtw_core::weights::owned::{OwnedTensor, OwnedTensors};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tensors(path: &Path) -> OwnedTensors {
    OwnedTensors::from_file(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn tensor<'a>(t: &'a OwnedTensors, name: &str) -> &'a OwnedTensor {
    t.tensors
        .iter()
        .find(|x| x.name == name)
        .unwrap_or_else(|| panic!("no tensor {name}"))
}

fn script<S: AsRef<OsStr>>(name: &str, args: &[S]) -> std::process::Output {
    Command::new("python3")
        .arg(repo().join("scripts").join(name))
        .args(args)
        .output()
        .expect("python3 runs")
}

/// [`script`], which must succeed (its stderr is the failure message).
fn script_ok<S: AsRef<OsStr>>(name: &str, args: &[S]) -> std::process::Output {
    let out = script(name, args);
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wtw-blob-scripts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `average-exports.py`: the mean of one export with itself is that export, tensor for tensor;
/// the mean of two exports of one network is their element-wise midpoint, its training
/// condition copied; exports of different networks are refused.
#[test]
fn averaged_exports_load_and_hold_the_element_wise_mean() {
    let a = repo().join("policies/go1-gaits-k10/policy.wtwb");
    let b = repo().join("policies/go1-gaits-k12/policy.wtwb");
    let (ta, tb) = (tensors(&a), tensors(&b));

    let same = scratch("same.wtwb");
    script_ok("average-exports.py", &[&same, &a, &a]);
    assert_eq!(tensors(&same), ta);

    let mid = scratch("mid.wtwb");
    script_ok("average-exports.py", &[&mid, &a, &b]);
    let tm = tensors(&mid);
    assert_eq!(tm.tensors.len(), ta.tensors.len());
    for x in &ta.tensors {
        let (y, m) = (tensor(&tb, &x.name), tensor(&tm, &x.name));
        assert_eq!(m.shape, x.shape, "{}", x.name);
        for ((p, q), r) in x.data.iter().zip(&y.data).zip(&m.data) {
            let expected = if x.name.starts_with("meta.") {
                *p
            } else {
                0.5 * (p + q)
            };
            assert!(
                (r - expected).abs() <= 1e-6 * (1.0 + expected.abs()),
                "{}",
                x.name
            );
        }
    }
    assert_ne!(tm, ta, "two different exports averaged to the first");

    let other_shape = repo().join("policies/go1-trot-small/policy.wtwb");
    let refused = scratch("refused.wtwb");
    let out = script("average-exports.py", &[&refused, &a, &other_shape]);
    assert!(
        !out.status.success(),
        "averaged a 15-frame and a 5-frame export"
    );
}

/// `blob-set-meta.py` (on `wtwb.py` since the scripts share it): the training condition it
/// writes is what the Rust reader finds, and every other tensor is left as it was.
#[test]
fn blob_set_meta_writes_the_training_condition_the_reader_sees() {
    let a = repo().join("policies/go1-gaits-k10/policy.wtwb");
    let copy = scratch("meta.wtwb");
    std::fs::copy(&a, &copy).unwrap();
    let flags = ["--delay-s", "0.02", "--actuator", "pd"].map(OsStr::new);
    let args: Vec<&OsStr> = std::iter::once(copy.as_os_str()).chain(flags).collect();
    script_ok("blob-set-meta.py", &args);
    let (before, after) = (tensors(&a), tensors(&copy));
    assert_eq!(tensor(&after, "meta.train_action_delay_s").data, [0.02]);
    assert_eq!(tensor(&after, "meta.train_actuator").data, [0.0]);
    assert_eq!(
        tensor(&before, "meta.train_actuator").data,
        [1.0],
        "K10 trained on the net"
    );
    for x in before
        .tensors
        .iter()
        .filter(|x| !x.name.starts_with("meta."))
    {
        assert_eq!(tensor(&after, &x.name), x, "{}", x.name);
    }
}

/// `blob-set-meta.py --inference`: the mark it writes is what the core reads (`Inference`),
/// written again it replaces (one tensor, never two), the training condition and every network
/// tensor stay as they were, and a half-given condition is refused.
#[test]
fn blob_set_meta_marks_the_inference_the_core_reads() {
    use wtw_core::symmetry::{Inference, META_INFERENCE};
    let a = repo().join("policies/go1-gaits-k10/policy.wtwb");
    let copy = scratch("inference.wtwb");
    std::fs::copy(&a, &copy).unwrap();
    let read = |p: &Path| Inference::from_source(&tensors(p).source());
    assert_eq!(
        read(&copy),
        Ok(Inference::AsTrained),
        "K10's file is unmarked"
    );
    for (flag, want) in [
        ("symmetrized", Inference::Symmetrized),
        ("symmetrized", Inference::Symmetrized),
        ("as-trained", Inference::AsTrained),
    ] {
        script_ok(
            "blob-set-meta.py",
            &[
                copy.as_os_str(),
                OsStr::new("--inference"),
                OsStr::new(flag),
            ],
        );
        assert_eq!(read(&copy), Ok(want), "{flag}");
        let after = tensors(&copy);
        let marks = after
            .tensors
            .iter()
            .filter(|t| t.name == META_INFERENCE)
            .count();
        assert_eq!(marks, 1);
        let before = tensors(&a);
        assert_eq!(after.tensors.len(), before.tensors.len() + 1);
        for x in &before.tensors {
            assert_eq!(tensor(&after, &x.name), x, "{}", x.name);
        }
    }
    let out = script(
        "blob-set-meta.py",
        &[
            copy.as_os_str(),
            OsStr::new("--delay-s"),
            OsStr::new("0.02"),
        ],
    );
    assert!(
        !out.status.success(),
        "a delay without an actuator was written"
    );
}

/// `command-columns.py` on K12's export prints what docs/training.md quotes ("Footswing's
/// learning-rate gain"): frequency reaches the body's first layer ~90, footswing (observed
/// ×0.15) ~1.3, and height and pitch, never trained, stay at their initialisation (< 1).
#[test]
fn command_columns_show_footswing_far_weaker_than_frequency_in_k12() {
    let k12 = repo().join("policies/go1-gaits-k12/policy.wtwb");
    let out = script_ok("command-columns.py", &[&k12]);
    let text = String::from_utf8(out.stdout).unwrap();
    let header: Vec<&str> = text
        .lines()
        .next()
        .unwrap()
        .split('|')
        .map(str::trim)
        .collect();
    let body: Vec<&str> = text
        .lines()
        .find(|l| l.contains("| body |"))
        .expect("a body row")
        .split('|')
        .map(str::trim)
        .collect();
    // Each cell is "norm (effect)": the effect of a full sweep of the command.
    let effect = |name: &str| -> f64 {
        let i = header.iter().position(|h| *h == name).unwrap();
        let cell = body[i];
        cell[cell.find('(').unwrap() + 1..cell.find(')').unwrap()]
            .parse()
            .unwrap()
    };
    assert!(effect("frequency") > 80.0, "{text}");
    assert!((1.0..2.0).contains(&effect("footswing")), "{text}");
    assert!(effect("height") < 1.0 && effect("pitch") < 1.0, "{text}");
}
