//! `wtw-sim infer` from outside: the upstream TorchScript adaptation module plus the stand-in
//! body reproduce the full-step reference vectors, one JSON line per case.

use std::path::PathBuf;
use std::process::Command;

fn data(p: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data")
        .join(p)
        .display()
        .to_string()
}

fn infer(input: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_wtw-sim"))
        .args([
            "infer",
            "--adaptation",
            &data("wtw-pretrain-v0/adaptation_module_latest.jit"),
        ])
        .args([
            "--body",
            &data("wtw-standin-body/wtw_standin_body.safetensors"),
            "--input",
            input,
        ])
        .output()
        .unwrap()
}

#[test]
fn infer_reproduces_the_full_step_reference() {
    let reference = data("wtw-standin-body/reference_vectors_full_step.json");
    let out = infer(&reference);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&reference).unwrap()).unwrap();
    let cases = doc["cases"].as_array().unwrap();
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), cases.len());
    for (line, case) in lines.iter().zip(cases) {
        assert_eq!(line["name"], case["name"]);
        for (key, want) in [
            ("latent", &case["latent"]),
            ("actions", &case["actions_f64"]),
        ] {
            let got = line[key].as_array().unwrap();
            let want = want.as_array().unwrap();
            assert_eq!(got.len(), want.len(), "{key}");
            for (g, w) in got.iter().zip(want) {
                let (g, w) = (g.as_f64().unwrap(), w.as_f64().unwrap());
                assert!(
                    (g - w).abs() <= 1e-4 * (1.0 + w.abs()),
                    "{} {key}: {g} vs {w}",
                    case["name"]
                );
            }
        }
    }
}

#[test]
fn infer_refuses_a_short_history_with_a_message() {
    let dir = std::env::temp_dir().join(format!("wtw-infer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("short.json");
    std::fs::write(
        &input,
        r#"{"cases":[{"name":"short","obs_history":[1,2,3]}]}"#,
    )
    .unwrap();
    let out = infer(&input.display().to_string());
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("short") && err.contains("2100"), "{err}");
}

/// Negative numbers are values in every subcommand (`--vx -0.5`), and bad values are one line
/// naming what is wrong.
#[test]
fn negative_numbers_are_values_and_bad_values_are_named() {
    let out = Command::new(env!("CARGO_BIN_EXE_wtw-sim"))
        .args([
            "run",
            "--scenario",
            "trot",
            "--vx",
            "-0.5",
            "--yaw",
            "-1",
            "--seconds",
            "0.2",
            "--json",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.lines().last().unwrap().contains("\"survival\""));
    for (args, why) in [
        (&["run", "--seconds", "-1"][..], "seconds"),
        (&["run", "--action-delay-ms", "-5"][..], "action delay"),
        (&["run", "--drop-prob", "-0.1"][..], "drop probability"),
        (&["bridge", "--state-latency-ms", "-1"][..], "latency"),
        (&["bridge", "--physics-hz", "-1000"][..], "physics-hz"),
        (&["bridge", "--actuator", "hydraulic"][..], "actuator"),
        // The actuator network runs every 5 ms: 1.5 kHz physics cannot hold it.
        (
            &["bridge", "--actuator", "net", "--physics-hz", "1500"][..],
            "actuator net",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_wtw-sim"))
            .args(args)
            .output()
            .unwrap();
        let line = wtw_testkit::refused_in_one_line(&out, &format!("{args:?}"));
        assert!(line.contains(why), "{args:?}: {line}");
    }
}
