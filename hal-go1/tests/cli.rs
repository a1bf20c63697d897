//! The `wtw-go1` tools end to end, inside a private network namespace: send → echo, replay →
//! record (byte-identical payloads), echo's JSON equals vectors.json's fields, doctor's verdicts.

use wtw_testkit as common;

use serde_json::Value;
use std::process::{Command, Stdio};
use std::time::Duration;
use wtw_hal_go1::lcm::eventlog::LogReader;

const BIN: &str = env!("CARGO_BIN_EXE_wtw-go1");

fn wtw(args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args).args(["--url", common::TEST_URL]);
    c
}

#[test]
fn send_then_echo_prints_the_fields_in_lcm_order_with_vectors_json_conventions() {
    if !common::enter_netns(
        "send_then_echo_prints_the_fields_in_lcm_order_with_vectors_json_conventions",
    ) {
        return;
    }
    let echo = wtw(&[
        "echo",
        "--channel",
        "rc_command",
        "--count",
        "1",
        "--seconds",
        "5",
    ])
    .stdout(Stdio::piped())
    .spawn()
    .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let sent = r#"{"mode": 2, "left_stick": [0.5, "nan"], "right_stick": ["-inf", "-0.0"], "right_lower_right_switch": 1}"#;
    assert!(wtw(&["send", "--channel", "rc_command", "--json", sent])
        .status()
        .unwrap()
        .success());
    let out = echo.wait_with_output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let line = text.lines().next().expect("one JSON line");
    let v: Value = serde_json::from_str(line).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    let lcm_order: Vec<&str> = wtw_hal_go1::lcm::RcCommand::FIELDS
        .iter()
        .map(|f| f.name)
        .collect();
    assert_eq!(keys, lcm_order, "fields in .lcm order: {line}");
    assert_eq!(v["mode"], 2);
    assert_eq!(v["left_stick"], serde_json::json!([0.5, "nan"]));
    assert_eq!(v["right_stick"], serde_json::json!(["-inf", "-0.0"]));
    assert_eq!(v["right_lower_right_switch"], 1);
    assert_eq!(v["knobs"], serde_json::json!([0.0, 0.0]));
    // Bad input is an error, not a message.
    assert!(!wtw(&[
        "send",
        "--channel",
        "rc_command",
        "--json",
        r#"{"mode": 1e9}"#
    ])
    .status()
    .unwrap()
    .success());
    assert!(
        !wtw(&["send", "--channel", "no_such_channel", "--json", "{}"])
            .status()
            .unwrap()
            .success()
    );
}

#[test]
fn replay_of_the_real_log_is_recorded_byte_identically_and_doctor_passes_the_channels() {
    if !common::enter_netns(
        "replay_of_the_real_log_is_recorded_byte_identically_and_doctor_passes_the_channels",
    ) {
        return;
    }
    let dir = std::env::temp_dir().join(format!("wtw-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let recorded = dir.join("rec.lcmlog");
    let sample = common::data_dir().join("go1_sample.lcmlog");
    let rec = wtw(&[
        "record",
        recorded.to_str().unwrap(),
        "--count",
        "3100",
        "--seconds",
        "8",
    ])
    .spawn()
    .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    // The log lasts 2 s; doctor listens for 1 s of it (after its 0.5 s self-test at most).
    let mut replay = wtw(&["replay", sample.to_str().unwrap()]).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let doc = wtw(&["doctor", "--seconds", "1.0"])
        .stdout(Stdio::piped())
        .output()
        .unwrap();
    assert!(replay.wait().unwrap().success());
    let rec = rec.wait_with_output().unwrap();
    assert!(rec.status.success());
    let report = String::from_utf8(doc.stdout).unwrap();
    println!("{report}");

    let original: Vec<(String, Vec<u8>)> =
        LogReader::new(std::fs::read(&sample).unwrap().as_slice())
            .map(|e| e.unwrap())
            .map(|e| (e.channel, e.data))
            .collect();
    let ours: Vec<(String, Vec<u8>)> = LogReader::new(std::fs::read(&recorded).unwrap().as_slice())
        .map(|e| e.unwrap())
        .map(|e| (e.channel, e.data))
        .collect();
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(ours.len(), original.len());
    assert!(
        ours == original,
        "recorded payloads differ from the replayed log"
    );

    for ch in ["state_estimator_data", "leg_control_data", "rc_command"] {
        // PASS normally; WARN if this loaded machine delayed the replay by more than 20 ms once.
        // Either way the channel must be seen at about the log's 500 Hz.
        let line = report
            .lines()
            .find(|l| l.starts_with("[PASS] ") || l.starts_with("[WARN] "))
            .and_then(|_| report.lines().find(|l| l.contains(&format!("] {ch}: "))))
            .unwrap_or_else(|| panic!("no verdict for {ch}:\n{report}"));
        assert!(!line.starts_with("[FAIL]"), "{line}");
        let rate: f64 = line
            .split("] ")
            .nth(1)
            .and_then(|r| r.split(": ").nth(1))
            .and_then(|r| r.split(' ').next())
            .and_then(|r| r.parse().ok())
            .unwrap_or_else(|| panic!("no rate in {line}"));
        assert!((300.0..=700.0).contains(&rate), "{line}");
    }
    assert!(report.contains("[PASS] self-test"));
    assert!(report.contains("[PASS] joint readings"));
    assert!(
        report.contains("[WARN] pd_plustau_targets"),
        "the log carries a controller's targets too"
    );
}

#[test]
fn doctor_reports_a_missing_bridge_and_a_missing_route() {
    if !common::enter_netns("doctor_reports_a_missing_bridge_and_a_missing_route") {
        return;
    }
    let out = wtw(&["doctor", "--seconds", "0.3"]).output().unwrap();
    let report = String::from_utf8(out.stdout).unwrap();
    assert!(!out.status.success());
    // The real-time verdict matches what this process may do (probed the same way).
    let permitted = wtw_rt::would_grant(1).is_ok();
    let expected = if permitted {
        "[PASS] real-time: SCHED_FIFO permitted"
    } else {
        "[WARN] real-time: "
    };
    assert!(report.contains(expected), "{report}");
    assert!(
        report.contains("[FAIL] leg_control_data: nothing received"),
        "{report}"
    );
    // A group with no route (only 239.0.0.0/8 is routed in the test namespace).
    let out = Command::new(BIN)
        .args([
            "doctor",
            "--seconds",
            "0.2",
            "--url",
            "udpm://224.1.2.3:7667?ttl=0",
        ])
        .output()
        .unwrap();
    let report = String::from_utf8(out.stdout).unwrap();
    assert!(report.contains("[FAIL] multicast route"), "{report}");
    assert!(
        report.contains("ip route add 224.0.0.0/4 dev"),
        "prints the fix: {report}"
    );
}

/// `--sequence` refuses what it cannot fly, before it touches the network.
#[test]
fn run_refuses_bad_sequence_bindings_with_a_reason() {
    let dir = std::env::temp_dir().join(format!("wtw-cli-seq-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let push = dir.join("push.json");
    std::fs::write(
        &push,
        r#"{"name": "p", "seconds": 2, "pushes": [{"at": 1, "duration": 0.1, "force": [50, 0, 0]}]}"#,
    )
    .unwrap();
    for (arg, why) in [
        ("sideways=leap", "up, right, down, left"),
        ("up", "BUTTON=SEQUENCE"),
        ("up=no-such-sequence", "built-ins"),
        (
            push.to_str().map(|p| format!("up={p}")).unwrap().leak(),
            "pushes",
        ),
    ] {
        let out = Command::new(BIN)
            .args([
                "run",
                "--policy",
                "default",
                "--no-status",
                "--sequence",
                arg,
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{arg} accepted");
        assert!(err.contains(why), "{arg}: {err}");
    }
}

/// The sequences embedded in the binary read as behaviour sequences, with the scenario files'
/// lengths.
#[test]
fn the_built_in_sequences_are_behaviour_sequences() {
    let out = Command::new(BIN).arg("sequences").output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for (name, seconds) in [("leap", "9.0"), ("dance", "16.0"), ("stride", "4.0")] {
        let line = text.lines().find(|l| l.starts_with(name)).expect(name);
        assert!(line.contains(&format!("{seconds} s")), "{line}");
    }
}

/// Negative numbers parse as values, and a value out of range is one line naming the option —
/// before the runner opens a socket.
#[test]
fn numeric_options_take_negative_values_and_bad_ones_are_named() {
    for (args, why) in [
        (&["--tilt-limit", "-0.5"][..], "--tilt-limit -0.5"),
        (&["--seconds", "-1"][..], "--seconds -1"),
        (&["--lateral-scale", "-0.1"][..], "--lateral-scale -0.1"),
        (&["--warm-lead-ms", "NaN"][..], "--warm-lead-ms NaN"),
        // SCHED_FIFO's range is 1..=99: refused before any system call, with the range.
        (
            &["--rt-priority", "0"][..],
            "--rt-priority 0: real-time priority 0 is outside SCHED_FIFO's 1..=99",
        ),
        (&["--rt-priority", "100"][..], "outside SCHED_FIFO's 1..=99"),
    ] {
        let out = Command::new(BIN)
            .args(["run", "--policy", "default", "--no-status"])
            .args(args)
            .output()
            .unwrap();
        let line = common::refused_in_one_line(&out, &format!("{args:?}"));
        assert!(line.contains(why), "{args:?}: {line}");
    }
}

/// `--rt-priority` as the machine allows it: where this process may use SCHED_FIFO (probed on a
/// throwaway thread), the runner's report says it ran at the asked priority; where it may not,
/// the runner refuses to start, in one line that names the refused call (it must not fly an
/// operator's real-time request as an ordinary thread).
#[test]
fn rt_priority_runs_the_loop_on_sched_fifo_or_refuses_to_start() {
    if !common::enter_netns("rt_priority_runs_the_loop_on_sched_fifo_or_refuses_to_start") {
        return;
    }
    let permitted = wtw_rt::would_grant(7).is_ok();
    let report = std::env::temp_dir().join(format!("wtw-go1-rt-{}.json", std::process::id()));
    let out = wtw(&[
        "run",
        "--policy",
        "default",
        "--no-status",
        "--rt-priority",
        "7",
    ])
    .args(["--seconds", "0.3", "--report-json"])
    .arg(&report)
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    if permitted {
        assert!(out.status.success(), "{err}");
        assert!(
            err.contains("SCHED_FIFO priority 7, memory not locked"),
            "{err}"
        );
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        std::fs::remove_file(&report).ok();
        assert_eq!(v["sched_fifo_priority"], 7, "{v}");
        println!("granted: {v}");
    } else {
        let line = common::refused_in_one_line(&out, "--rt-priority 7");
        assert!(
            line.contains("--rt-priority 7: pthread_setschedparam"),
            "{line}"
        );
        println!("refused here: {line}");
    }
}

/// `--mlock` adds the memory lock, or refuses in one line that says how to allow it; without
/// `--rt-priority` it is refused by the parser.
#[test]
fn mlock_locks_memory_beside_the_scheduler_or_refuses_to_start() {
    if !common::enter_netns("mlock_locks_memory_beside_the_scheduler_or_refuses_to_start") {
        return;
    }
    let permitted = wtw_rt::would_grant(7).is_ok();
    let out = wtw(&["run", "--policy", "default", "--no-status"])
        .args(["--rt-priority", "7", "--mlock", "--seconds", "0.2"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        assert!(permitted);
        assert!(
            err.contains("SCHED_FIFO priority 7, memory locked"),
            "{err}"
        );
    } else {
        let line = common::refused_in_one_line(&out, "--mlock");
        assert!(
            line.contains("pthread_setschedparam") || line.contains("ulimit -l"),
            "{line}"
        );
    }
    let out = wtw(&["run", "--policy", "default", "--no-status", "--mlock"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--rt-priority"),
        "--mlock alone is refused"
    );
}

/// `wtw-go1 run --policy default` for 0.2 s with `extra` flags, on the namespace's loopback (no
/// bridge: it waits for state and ends): its stderr and its report.
fn brief_run_report(tag: &str, policy: &str, extra: &[&str]) -> (String, Value) {
    let report = std::env::temp_dir().join(format!("wtw-go1-{tag}-{}.json", std::process::id()));
    let mut args = vec!["run", "--policy", policy, "--no-status", "--seconds", "0.2"];
    args.extend_from_slice(extra);
    let out = wtw(&args)
        .arg("--report-json")
        .arg(&report)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    std::fs::remove_file(&report).ok();
    (stderr, v)
}

/// Without `--rt-priority` the loop stays an ordinary thread, and the report says so.
#[test]
fn without_rt_priority_the_report_says_the_loop_was_not_real_time() {
    if !common::enter_netns("without_rt_priority_the_report_says_the_loop_was_not_real_time") {
        return;
    }
    let (_, v) = brief_run_report("nort", "default", &[]);
    // The runner keeps the scheduler it was started with (none unless the test runs under chrt).
    assert_eq!(
        v["sched_fifo_priority"],
        serde_json::json!(wtw_rt::current_fifo_priority()),
        "{v}"
    );
    // The embedded default's file is marked symmetrized, so it flies so without a flag.
    assert_eq!(v["symmetrized"], true, "{v}");
}

/// `--symmetrize` is accepted and the report says so (with no bridge no state comes, so no
/// tick is inferred here; the wrapper's history length is checked at compile time in the
/// core). What it does to the walk is flown on the virtual Go1 (sim-harness `bridge_e2e`,
/// `the_symmetrized_runner_holds_its_heading_at_a_zero_command`).
#[test]
fn symmetrize_is_accepted_and_reported() {
    if !common::enter_netns("symmetrize_is_accepted_and_reported") {
        return;
    }
    // A file marked "as trained" (the default's weights: the default itself is marked
    // symmetrized, so it would report symmetrized without the flag): plain without the flag,
    // symmetrized by it.
    let path = default_marked(wtw_core::symmetry::Inference::AsTrained.value(), "plain");
    let plain = path.to_str().unwrap();
    let (stderr, v) = brief_run_report("plain", plain, &[]);
    assert!(!stderr.contains("policy symmetrized"), "{stderr}");
    assert_eq!(v["symmetrized"], false, "{v}");
    let (stderr, v) = brief_run_report("sym", plain, &["--symmetrize"]);
    assert!(
        stderr.contains("policy symmetrized (--symmetrize)"),
        "{stderr}"
    );
    assert_eq!(v["symmetrized"], true, "{v}");
    std::fs::remove_file(path).ok();
}

/// A copy of the default policy file with `meta.inference` = `v` (in place of its own mark),
/// at a fresh temporary path.
fn default_marked(v: f32, name: &str) -> std::path::PathBuf {
    use wtw_core::symmetry::Inference;
    let mut t =
        wtw_core::weights::owned::OwnedTensors::from_bytes(wtw_core::default_policy::wtwb())
            .unwrap();
    let mut mark = Inference::Symmetrized.to_tensor();
    mark.data = vec![v];
    t.set(mark);
    let path = std::env::temp_dir().join(format!("wtw-go1-{name}-{}.wtwb", std::process::id()));
    std::fs::write(&path, t.to_blob().unwrap()).unwrap();
    path
}

/// A policy file marked `meta.inference` = 1 runs symmetrized without the flag, and
/// `--as-trained` overrides it; a misspelt mark is warned about and not read.
#[test]
fn a_policy_file_marked_symmetrized_runs_symmetrized() {
    if !common::enter_netns("a_policy_file_marked_symmetrized_runs_symmetrized") {
        return;
    }
    let path = default_marked(wtw_core::symmetry::Inference::Symmetrized.value(), "marked");
    let sym = path.to_str().unwrap();
    let (stderr, v) = brief_run_report("marked", sym, &[]);
    assert!(stderr.contains("its file says so"), "{stderr}");
    assert_eq!(v["symmetrized"], true, "{v}");
    let (stderr, v) = brief_run_report("marked-plain", sym, &["--as-trained"]);
    assert!(!stderr.contains("policy symmetrized"), "{stderr}");
    assert_eq!(v["symmetrized"], false, "{v}");
    std::fs::remove_file(path).ok();

    // A misspelt mark is not read (the file runs as trained), and the runner says so.
    // The default's own mark out, so that only the misspelt one is left to (not) read.
    let mut t =
        wtw_core::weights::owned::OwnedTensors::from_bytes(wtw_core::default_policy::wtwb())
            .unwrap();
    t.tensors
        .retain(|x| x.name != wtw_core::symmetry::META_INFERENCE);
    let mut typo = wtw_core::symmetry::Inference::Symmetrized.to_tensor();
    typo.name = "meta.inferences".into();
    t.tensors.push(typo);
    let path = std::env::temp_dir().join(format!("wtw-go1-typo-{}.wtwb", std::process::id()));
    std::fs::write(&path, t.to_blob().unwrap()).unwrap();
    let (stderr, v) = brief_run_report("typo", path.to_str().unwrap(), &[]);
    assert!(
        stderr.contains("unknown meta tensor meta.inferences"),
        "{stderr}"
    );
    assert_eq!(v["symmetrized"], false, "{v}");
    std::fs::remove_file(path).ok();
}

/// A mark that is neither 0 nor 1 is refused before the runner opens a socket, whatever the
/// flags say (they override a well-formed mark, never a malformed one).
#[test]
fn a_malformed_inference_mark_is_refused_whatever_the_flags() {
    let bad = default_marked(0.5, "badmark");
    for flags in [&[][..], &["--symmetrize"], &["--as-trained"]] {
        let mut args = vec!["run", "--policy", bad.to_str().unwrap(), "--no-status"];
        args.extend_from_slice(flags);
        let out = wtw(&args).args(["--seconds", "0.2"]).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{flags:?}: {stderr}");
        assert!(stderr.contains("meta.inference"), "{flags:?}: {stderr}");
    }
    std::fs::remove_file(bad).ok();
    // And the two flags together are refused, on any file.
    let out = wtw(&[
        "run",
        "--policy",
        "default",
        "--symmetrize",
        "--as-trained",
        "--no-status",
    ])
    .output()
    .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("cannot be used with"), "{stderr}");
}
