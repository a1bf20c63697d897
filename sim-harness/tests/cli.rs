//! The command line as the README and CI use it.

use std::process::Command;

fn wtw_sim(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wtw-sim"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

#[test]
fn run_json_last_line_has_the_issue_keys_and_plots_are_written() {
    let dir = std::env::temp_dir().join(format!("wtw-sim-cli-{}", std::process::id()));
    let dir_s = dir.to_str().unwrap();
    let (ok, stdout) = wtw_sim(&[
        "run",
        "--policy",
        "zero",
        "--scenario",
        "stand",
        "--seconds",
        "2",
        "--json",
        "--plot",
        dir_s,
    ]);
    assert!(ok, "{stdout}");
    let last = stdout.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    for key in [
        "survival",
        "r_vx",
        "r_wz",
        "r_cf",
        "r_cv",
        "mean_power_w",
        "mean_base_height_m",
        "controller_us_p50",
        "controller_us_p99",
        "controller_us_max",
        "deadline_misses",
    ] {
        assert!(v[key].is_number(), "{key} missing in {last}");
    }
    assert_eq!(v["survival"], 1.0);
    assert!(
        stdout.contains("does not walk"),
        "the zero policy must say what it is"
    );
    for f in ["contacts.png", "velocity.png", "torques.png"] {
        assert!(
            dir.join(f)
                .metadata()
                .map(|m| m.len() > 1000)
                .unwrap_or(false),
            "{f}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The default policy trots sideways on a lateral command, in its sign (measured over 6 s:
/// mean vy 0.18 for +0.3, −0.14 for −0.3; about half the command, docs/results.md "Lateral
/// velocity"), and `run --json` reports vy.
#[test]
fn a_lateral_command_moves_the_default_trot_sideways() {
    for (vy, sign) in [("0.3", 1.0), ("-0.3", -1.0)] {
        let (ok, stdout) = wtw_sim(&[
            "run",
            "--scenario",
            "trot",
            "--vx",
            "0",
            "--vy",
            vy,
            "--seconds",
            "6",
            "--json",
        ]);
        assert!(ok, "{stdout}");
        let v: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
        let mean_vy = v["mean_vy"].as_f64().expect("mean_vy in run --json");
        assert_eq!(v["survival"], 1.0);
        assert!(sign * mean_vy > 0.08, "vy command {vy}: mean vy {mean_vy}");
    }
}

#[test]
fn overrides_reach_the_command_and_bad_input_fails_cleanly() {
    let (ok, stdout) = wtw_sim(&[
        "run",
        "--scenario",
        "trot",
        "--seconds",
        "1",
        "--vx",
        "9",
        "--json",
    ]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    // vx 9 is outside the trained ±5 range: the controller clamps it on each of the 50 ticks.
    assert_eq!(v["clamped_ticks"], 50);
    let (ok, _) = wtw_sim(&["run", "--scenario", "no-such-scenario"]);
    assert!(!ok);
    let (ok, _) = wtw_sim(&["run", "--gait", "gallop", "--seconds", "1"]);
    assert!(!ok);
}

#[test]
fn go2_walk_json_has_the_issue_keys() {
    let (ok, stdout) = wtw_sim(&[
        "run",
        "--robot",
        "go2",
        "--scenario",
        "walk",
        "--vx",
        "0.5",
        "--seconds",
        "4",
        "--json",
    ]);
    assert!(ok, "{stdout}");
    let v: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    for key in [
        "walks",
        "mean_vx",
        "mean_vy",
        "mean_yaw_rate",
        "mean_base_height_m",
    ] {
        assert!(!v[key].is_null(), "{key}");
    }
    assert_eq!(v["walks"], true);
}

/// `run` flies a policy file the way its `meta.inference` says (the JSON's `policy` label ends
/// in "(symmetrized)"), `--as-trained` overrides the mark, and the two flags together are
/// refused.
#[test]
fn run_flies_a_file_as_its_inference_mark_says() {
    use wtw_core::symmetry::Inference;
    use wtw_core::weights::owned::OwnedTensors;
    let mut t = OwnedTensors::from_bytes(wtw_core::default_policy::wtwb()).unwrap();
    // Whatever the default's own mark, this copy carries exactly one: symmetrized.
    t.set(Inference::Symmetrized.to_tensor());
    let path = std::env::temp_dir().join(format!("wtw-sim-cli-marked-{}.wtwb", std::process::id()));
    std::fs::write(&path, t.to_blob().unwrap()).unwrap();
    let p = path.to_str().unwrap();
    let label = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--policy",
            p,
            "--scenario",
            "trot",
            "--seconds",
            "0.4",
            "--json",
        ];
        args.extend_from_slice(extra);
        let (ok, stdout) = wtw_sim(&args);
        assert!(ok, "{extra:?}: {stdout}");
        let v: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
        v["policy"].as_str().unwrap().to_string()
    };
    assert_eq!(label(&[]), format!("{p} (symmetrized)"));
    assert_eq!(label(&["--symmetrize"]), format!("{p} (symmetrized)"));
    assert_eq!(label(&["--as-trained"]), p);
    let both = Command::new(env!("CARGO_BIN_EXE_wtw-sim"))
        .args([
            "run",
            "--policy",
            p,
            "--symmetrize",
            "--as-trained",
            "--seconds",
            "0.4",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&both.stderr);
    assert!(!both.status.success(), "both flags at once were accepted");
    assert!(stderr.contains("cannot be used with"), "{stderr}");
    std::fs::remove_file(&path).ok();
}

/// `run --trace` writes one CSV row per control tick: the footswing target rises to the
/// command at mid-swing and is 0 through stance, and the default trot's feet leave the ground
/// while the schedule swings them.
#[test]
fn run_trace_writes_every_tick_with_the_swing_targets() {
    let path = std::env::temp_dir().join(format!("wtw-sim-trace-{}.csv", std::process::id()));
    let path_s = path.to_str().unwrap();
    let (ok, stdout) = wtw_sim(&[
        "run",
        "--scenario",
        "trot",
        "--seconds",
        "3",
        "--footswing",
        "0.12",
        "--trace",
        path_s,
    ]);
    assert!(ok, "{stdout}");
    let text = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 9 + 4 * 4 + 3 * 12);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 150, "3 s at 50 Hz");
    let mut peak: f64 = 0.0;
    let (mut swing_ticks, mut lifted) = (0, 0);
    for foot in ["FR", "FL", "RR", "RL"] {
        let (target, desired, z) = (
            col(&format!("swing_target_{foot}")),
            col(&format!("desired_contact_{foot}")),
            col(&format!("foot_z_{foot}")),
        );
        for r in &rows[50..] {
            assert!(r[target] >= 0.0 && r[target] <= 0.12 + 1e-6);
            if r[desired] > 0.9 {
                assert_eq!(r[target], 0.0, "a target in stance");
            }
            if r[desired] < 0.05 {
                swing_ticks += 1;
                lifted += usize::from(r[z] > 0.02);
            }
            peak = peak.max(r[target]);
        }
    }
    assert!(peak > 0.1, "the target peaks at the command: {peak}");
    assert!(
        lifted * 10 > swing_ticks * 8,
        "{lifted} of {swing_ticks} swing ticks above 2 cm"
    );
}
