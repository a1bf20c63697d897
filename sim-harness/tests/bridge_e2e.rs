//! The whole stack end to end, as on the robot: the virtual Go1 (`wtw-sim bridge`) plays the
//! robot bridge over real LCM sockets in a private network namespace, and the unmodified robot
//! runner (`wtw-go1 run --policy default`, the embedded default policy) flies it. Every check is
//! made from the bridge's summary (what the robot did, from the simulator's truth) and the
//! runner's report. The bridge's drives and command latency are the default policy's training
//! condition (its actuator model and action delay). Runs in real time: each test lasts its RC
//! script's length.
//!
//! `wtw-go1` is found beside this package's `wtw-sim` binary: `cargo test --workspace` builds
//! both into the same folder.

use serde_json::Value;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use wtw_testkit as common;

/// The default policy's trot at the stick's 0.5 m/s through the bridge: measured 0.59–0.63 m/s
/// with leg K30's 1550, symmetrized, on 2026-12-21 (walk 0.633, the trot button 0.594, the
/// sequence 0.619, the remote-loss drill's walk 0.616 and `rc_back` 0.618, the lossy link's walk
/// 0.628; K10's 600, the default before, trotted 0.34–0.36), with a margin: a default as slow as
/// K10's fails.
const WALK_VX: std::ops::Range<f64> = 0.45..0.8;

fn wtw_sim() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_wtw-sim"))
}

fn wtw_go1() -> PathBuf {
    let p = wtw_sim().with_file_name("wtw-go1");
    assert!(
        p.is_file(),
        "{} is missing: build it with the workspace (`cargo test --workspace` or `cargo build -p wtw-hal-go1`)",
        p.display()
    );
    p
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wtw-bridge-e2e-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Bridge flags that fly `policy` (a file, or `default`) at its training condition
/// (`wtw_sim::bridge::drives_for`: its actuator model as the drives, its action delay less the
/// runner's share as command latency).
fn training_condition_of(policy: &str) -> Vec<String> {
    let trained = wtw_sim::policy::PolicySpec::parse(policy, None)
        .unwrap()
        .trained()
        .expect("the policy names its training condition");
    let (actuator, latency_ms) = wtw_sim::bridge::drives_for(&trained);
    vec![
        "--actuator".into(),
        actuator.name().into(),
        "--cmd-latency-ms".into(),
        format!("{latency_ms}"),
    ]
}

fn spawn_bridge(rc: &str, policy: &str, extra: &[&str]) -> Child {
    Command::new(wtw_sim())
        .args(["bridge", "--rc", rc, "--json"])
        .args(training_condition_of(policy))
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start wtw-sim bridge")
}

fn spawn_runner(seconds: f64, report: &std::path::Path, policy: &str, extra: &[&str]) -> Child {
    Command::new(wtw_go1())
        .args(["run", "--policy", policy, "--no-status"])
        .args(extra)
        .arg("--seconds")
        .arg(format!("{seconds}"))
        .arg("--report-json")
        .arg(report)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start wtw-go1 run")
}

fn bridge_summary(child: Child) -> Value {
    let out = child.wait_with_output().expect("wait for the bridge");
    assert!(out.status.success(), "wtw-sim bridge failed");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().expect("the bridge printed its summary");
    let v: Value = serde_json::from_str(line).expect("summary JSON");
    println!("bridge summary: {v}");
    // A bridge that could not keep its 500 Hz (a starved machine) says so before any
    // behavioural assertion fails for that reason.
    let late = v["late_ticks"].as_u64().unwrap_or(0);
    let ticks = v["ticks"].as_u64().unwrap_or(1);
    assert!(
        late * 20 < ticks,
        "the virtual bridge fell behind real time on {late} of {ticks} ticks: the machine is overloaded"
    );
    v
}

/// Stops the runner as an operator would (Ctrl-C: it publishes damping and writes its report),
/// right after the bridge has ended, before its watchdog sees the silence.
fn runner_report(mut child: Child, path: &std::path::Path) -> Value {
    let int = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(int.success());
    assert!(
        child.wait().expect("wait for the runner").success(),
        "wtw-go1 run failed"
    );
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    println!("runner report: {v}");
    v
}

/// Bridge and runner side by side for `rc`; the runner is stopped when the bridge ends, so its
/// exit (which damps) is not part of the run.
fn fly(name: &str, rc: &str, bridge_args: &[&str]) -> (Value, Value) {
    fly_with(name, rc, bridge_args, &[])
}

fn fly_with(name: &str, rc: &str, bridge_args: &[&str], runner_args: &[&str]) -> (Value, Value) {
    fly_policy(name, rc, "default", bridge_args, runner_args)
}

/// As [`fly_with`], the runner flying `policy` (a file, or `default`), the bridge's drives and
/// latency at that policy's training condition.
fn fly_policy(
    name: &str,
    rc: &str,
    policy: &str,
    bridge_args: &[&str],
    runner_args: &[&str],
) -> (Value, Value) {
    let dir = scratch(name);
    let report = dir.join("runner.json");
    let bridge = spawn_bridge(rc, policy, bridge_args);
    std::thread::sleep(Duration::from_millis(200));
    let seconds = wtw_sim::bridge::rc_script::RcScript::load(rc)
        .unwrap()
        .seconds;
    let runner = spawn_runner(seconds + 30.0, &report, policy, runner_args);
    let summary = bridge_summary(bridge);
    (summary, runner_report(runner, &report))
}

fn phase<'a>(s: &'a Value, name: &str) -> &'a Value {
    s["phases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == name)
        .unwrap_or_else(|| panic!("no phase {name}"))
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// The operator run: R2, R2, stick forward 5 s, the pronk, bound and pace buttons, back
/// to trot, faster steps, sticks to zero, R2 to the default pose.
#[test]
fn the_runner_flies_the_virtual_go1_through_the_operator_sequence() {
    if !common::enter_netns("the_runner_flies_the_virtual_go1_through_the_operator_sequence") {
        return;
    }
    let (s, r) = fly("walk", "walk", &[]);
    assert_eq!(s["fell_at"], Value::Null, "stayed up");
    assert_eq!(f(&s, "survival"), 1.0);
    // The runner publishes from the first state on, at 50 Hz.
    assert!((49.0..51.0).contains(&f(&s, "command_rate_hz")), "rate");
    assert!(f(&s, "max_command_gap_ms") < 100.0, "gap");
    assert!(
        f(&s, "first_command_at") < 1.0,
        "publishes a hold from the first state on"
    );
    assert_eq!(s["first_damping_command_at"], Value::Null, "never damped");

    let hold = phase(&s, "calibrate");
    assert!(
        f(hold, "target_error_end") < 0.02,
        "calibrated to the default pose"
    );
    let trot = phase(&s, "trot_in_place");
    assert_eq!(trot["gait"], "trot");
    assert!(f(trot, "mean_vx").abs() < 0.2);
    // vx 0.5 m/s from the stick (3.5·ly): measured 0.63 here with leg K30's 1550, the default
    // since 2026-12-21 (0.35 with K10's 600, 0.47 with K5's 1100); the band is the regression
    // guard, the slowest of the measurements above −0.14, the fastest +0.17 (WALK_VX).
    let walk = phase(&s, "walk");
    assert_eq!(walk["gait"], "trot");
    let vx = f(walk, "mean_vx");
    assert!(WALK_VX.contains(&vx), "walk vx {vx}");
    assert!(f(walk, "mean_vy").abs() < 0.1);
    // B, X, Y: the gait buttons switch the gait while walking (the feet's contacts name the
    // gait), near the commanded 3 Hz, and it keeps walking forward. Bands from runs of the
    // four-gait exports with a margin: step rates 2.27–3.06 Hz, the bound the slowest walker
    // (0.12–0.48 m/s).
    for (button_phase, gait) in [
        ("pronk_button", "pronk"),
        ("bound_button", "bound"),
        ("pace_button", "pace"),
    ] {
        let p = phase(&s, button_phase);
        assert_eq!(p["gait"], gait, "{button_phase}: {p}");
        assert!((2.0..4.0).contains(&f(p, "step_hz")), "{button_phase}: {p}");
        assert!(f(p, "mean_vx") > 0.05, "{button_phase}: {p}");
        assert!(f(p, "damping_fraction") == 0.0);
    }
    let back = phase(&s, "trot_button");
    assert_eq!(back["gait"], "trot");
    assert!(WALK_VX.contains(&f(back, "mean_vx")), "{back}");
    // Right stick up: step frequency 4 Hz against 3 Hz.
    let fast = phase(&s, "fast_steps");
    assert!(
        f(fast, "step_hz") > f(walk, "step_hz") + 0.4,
        "faster steps: {} vs {}",
        f(fast, "step_hz"),
        f(walk, "step_hz")
    );
    let zero = phase(&s, "sticks_zero");
    assert!(f(zero, "mean_vx").abs() < 0.2, "stopped");
    // R2 while running: ramp to the default pose and hold it.
    let pause = phase(&s, "pause");
    assert!(
        f(pause, "target_error_end") < 0.02,
        "holding the default pose"
    );
    assert_eq!(f(pause, "damping_fraction"), 0.0);
    assert!(f(pause, "mean_vx").abs() < 0.1);
    assert_eq!(r["final_phase"], "press-R2-to-start");
    assert_eq!(r["damping_entries"], 0);
    // The default's file is marked symmetrized: the runner flies it so without a flag.
    assert_eq!(
        r["symmetrized"], true,
        "the default's mark reaches the runner"
    );
    println!(
        "in→out through the real loop: runner latency p50 {} µs / p99 {} µs, state age p99 {} µs; bridge-seen p50 {:.0} µs / p99 {:.0} µs",
        r["latency"]["p50_us"], r["latency"]["p99_us"], r["state_age"]["p99_us"],
        f(&s, "latency_us_p50"), f(&s, "latency_us_p99")
    );
}

#[test]
fn a_100_ms_state_silence_damps_within_three_periods_and_needs_r2_to_walk_again() {
    if !common::enter_netns(
        "a_100_ms_state_silence_damps_within_three_periods_and_needs_r2_to_walk_again",
    ) {
        return;
    }
    let (s, r) = fly("silence", "state-silence", &[]);
    let damped = f(&s, "first_damping_command_at");
    // Silence from 6.000 s; the last state was published at 5.998 s: 3 periods = 60 ms, plus
    // the bridge's 2 ms grid and scheduling on a loaded machine.
    assert!(
        (6.0..6.0 + 0.085).contains(&damped),
        "first damping command at {damped} s"
    );
    let after = phase(&s, "after_silence");
    assert_eq!(
        f(after, "damping_fraction"),
        1.0,
        "stays damped although state is back"
    );
    let stand = phase(&s, "stand_again");
    assert_eq!(f(stand, "damping_fraction"), 0.0, "R2: stands up");
    assert!(f(stand, "target_error_end") < 0.02);
    let again = phase(&s, "walk_again");
    assert_eq!(f(again, "damping_fraction"), 0.0);
    assert_eq!(again["gait"], "trot", "R2: walking again");
    assert_eq!(r["damping_entries"], 1);
}

#[test]
fn a_nan_joint_reading_latches_damping() {
    if !common::enter_netns("a_nan_joint_reading_latches_damping") {
        return;
    }
    let (s, r) = fly("nan", "nan-joint", &[]);
    let damped = f(&s, "first_damping_command_at");
    assert!((6.0..6.05).contains(&damped), "damping at {damped} s");
    assert_eq!(f(phase(&s, "after_nan"), "damping_fraction"), 1.0);
    assert_eq!(r["final_phase"], "DAMPING");
}

#[test]
fn a_lost_remote_stops_the_walk_and_its_return_resumes_it() {
    if !common::enter_netns("a_lost_remote_stops_the_walk_and_its_return_resumes_it") {
        return;
    }
    let (s, r) = fly("rc", "rc-unplug", &[]);
    assert_eq!(s["fell_at"], Value::Null);
    assert!(f(phase(&s, "walk"), "mean_vx") > WALK_VX.start);
    let lost = phase(&s, "rc_unplugged");
    assert!(f(lost, "mean_vx").abs() < 0.2, "stopped walking");
    assert_eq!(lost["gait"], "trot", "still balancing");
    assert_eq!(f(lost, "damping_fraction"), 0.0);
    assert!(
        f(phase(&s, "rc_back"), "mean_vx") > WALK_VX.start,
        "walking again"
    );
    assert_eq!(r["rc_losses"], 1);
}

#[test]
fn lossy_duplicating_reordering_state_link_walks_on_newest_state_only() {
    if !common::enter_netns("lossy_duplicating_reordering_state_link_walks_on_newest_state_only") {
        return;
    }
    let (s, r) = fly(
        "lossy",
        "walk",
        &[
            // The walk and the pronk (the bound that follows is not part of this drill).
            "--seconds",
            "13.5",
            "--state-loss",
            "0.2",
            "--state-duplicate",
            "0.05",
            "--state-reorder",
            "0.05",
            "--state-latency-ms",
            "1",
            "--state-jitter-ms",
            "1",
        ],
    );
    let link = &s["state_link"];
    assert!(f(link, "dropped") > 0.15 * f(link, "offered"));
    assert!(f(link, "reordered") > 0.0 && f(link, "duplicated") > 0.0);
    // Every duplicate arrives after its original, and a reordered datagram is overtaken by
    // the next ones of its channel (unless those are lost too): the runner must refuse about
    // all of them (a margin for the bridge's first 0.2 s before the runner listens).
    let late = f(link, "duplicated") + f(link, "reordered");
    let refused = r["out_of_order_dropped"].as_f64().unwrap();
    assert!(
        refused >= 0.85 * late && refused <= 1.02 * late,
        "refused {refused} of {late} duplicated or reordered datagrams"
    );
    // It keeps walking (a damped run would show damping commands instead).
    assert_eq!(s["first_damping_command_at"], Value::Null);
    assert_eq!(s["fell_at"], Value::Null);
    let walk = phase(&s, "walk");
    assert_eq!(walk["gait"], "trot");
    assert!(WALK_VX.contains(&f(walk, "mean_vx")), "{walk}");
}

/// Kills the runner (SIGKILL: no exit damping) at about 7 s of the bridge's clock.
fn fly_and_kill(name: &str, bridge_args: &[&str]) -> Value {
    let dir = scratch(name);
    let bridge = spawn_bridge("runner-kill", "default", bridge_args);
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_millis(200));
    let mut runner = spawn_runner(30.0, &dir.join("runner.json"), "default", &[]);
    std::thread::sleep(Duration::from_secs(7).saturating_sub(t0.elapsed()));
    runner.kill().unwrap();
    runner.wait().unwrap();
    bridge_summary(bridge)
}

#[test]
fn a_killed_runner_leaves_the_stock_bridge_holding_and_a_watchdog_bridge_damping() {
    if !common::enter_netns(
        "a_killed_runner_leaves_the_stock_bridge_holding_and_a_watchdog_bridge_damping",
    ) {
        return;
    }
    // Stock bridge: the last walking target is held at kp 20 for ever (upstream F6).
    let s = fly_and_kill("kill-stock", &[]);
    let last = f(&s, "last_command_at");
    assert!((6.3..7.8).contains(&last), "killed at {last} s");
    assert_eq!(s["watchdog_tripped_at"], Value::Null);
    let killed = phase(&s, "runner_killed");
    assert_eq!(killed["commands"], 0);
    assert!(
        f(killed, "target_error_end") > 0.05,
        "a stride's target, not the default pose"
    );
    // With a watchdog the bridge damps 100 ms after the last command and the trunk sinks.
    let w = fly_and_kill("kill-watchdog", &["--watchdog-ms", "100"]);
    // Counted from when the last command took effect; the bridge checks once per 2 ms tick.
    let last = f(&w, "last_command_applied_at");
    let trip = f(&w, "watchdog_tripped_at");
    assert!(
        (0.0999..0.108).contains(&(trip - last)),
        "tripped {:.4} s after",
        trip - last
    );
    assert_eq!(w["watchdog_trips"], 1);
    // Damped, the trunk sinks to the ground. (The stock bridge's hold is no safety net either:
    // whether a held mid-stride target keeps the trunk up depends on the stride — trot-small's
    // did, the four-gait default's tipped the robot over within a second — so its height is
    // printed, not asserted.)
    let sunk = f(phase(&w, "runner_killed"), "mean_height");
    eprintln!(
        "after the kill: stock bridge trunk {:.3} m (fell at {}), watchdog bridge {sunk:.3} m",
        f(killed, "mean_height"),
        s["fell_at"]
    );
    assert!(sunk < 0.15, "damped trunk at {sunk} m");
}

/// An operator sequence from a data file (the `stride` scenario), bound to d-pad up: it runs
/// over the sticks, ends by itself, runs again after another button re-arms up, and R2 aborts it
/// back to the sticks without a pause.
#[test]
fn a_dpad_behaviour_sequence_flies_and_r2_aborts_it() {
    if !common::enter_netns("a_dpad_behaviour_sequence_flies_and_r2_aborts_it") {
        return;
    }
    let (s, r) = fly_with("sequence", "sequence", &[], &["--sequence", "up=stride"]);
    assert_eq!(s["fell_at"], Value::Null);
    let run = phase(&s, "sequence");
    assert!(
        WALK_VX.contains(&f(run, "mean_vx")),
        "the sequence walks (sticks idle)"
    );
    assert_eq!(run["gait"], "trot");
    assert!(
        f(phase(&s, "after_sequence"), "mean_vx").abs() < 0.2,
        "and stops by itself"
    );
    let aborted = phase(&s, "aborted");
    assert!(
        f(aborted, "mean_vx").abs() < 0.2,
        "aborted: back to the idle sticks"
    );
    assert_eq!(f(aborted, "damping_fraction"), 0.0);
    assert!(
        f(aborted, "target_error_end") > 0.05,
        "still walking, not paused to the pose"
    );
    assert_eq!(r["sequences_started"], 2);
    assert_eq!(r["sequences_finished"], 1);
    assert_eq!(r["sequences_aborted"], 1);
    assert_eq!(r["final_phase"], "running");
}

/// `wtw-go1 run --symmetrize` on the virtual Go1: at a zero command leg K10's plain pronk and
/// pace turn (the premise, ~0.2 rad/s in `wtw-sim run`), and the symmetrized runner holds
/// its heading in the pace entered from the trot in place and in the pronk entered from that
/// pace, still pacing and pronking (the gait named from the feet's contacts) on the spot; a
/// pace entered from the pronk turns less than half as fast as the plain one's. The same core
/// wrapper as `wtw-sim run --symmetrize` (docs/results.md, "Symmetrized inference"), here through
/// the real runner, LCM and the bridge's latency. K10's 600 (the default before K30) flies: the
/// premise needs a plain policy that turns faster than 0.1 rad/s, and the default since K30
/// turns at 0.095 pronking and 0.036 pacing in `wtw-sim run`.
#[test]
fn the_symmetrized_runner_holds_its_heading_at_a_zero_command() {
    if !common::enter_netns("the_symmetrized_runner_holds_its_heading_at_a_zero_command") {
        return;
    }
    let k10 = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/go1-gaits-k10/policy.wtwb"
    );
    let turn = |s: &Value, name: &str| -> f64 {
        let p = phase(s, name);
        println!(
            "{name}: gait {} at {:.2} Hz, vx {:+.3} m/s, yaw rate {:+.3} rad/s",
            p["gait"],
            f(p, "step_hz"),
            f(p, "mean_vx"),
            f(p, "mean_yaw_rate")
        );
        f(p, "mean_yaw_rate")
    };
    let (plain, rp) = fly_policy("in-place-plain", "in-place", k10, &[], &[]);
    assert_eq!(rp["symmetrized"], false);
    let (sym, r) = fly_policy("in-place-sym", "in-place", k10, &[], &["--symmetrize"]);
    assert_eq!(r["symmetrized"], true);
    for s in [&plain, &sym] {
        assert_eq!(s["fell_at"], Value::Null, "stayed up");
    }
    let plain_turn = [
        turn(&plain, "pronk_in_place"),
        turn(&plain, "pace_in_place"),
    ];
    let sym_turn = [turn(&sym, "pronk_in_place"), turn(&sym, "pace_in_place")];
    let after = [
        turn(&plain, "pace_after_pronk"),
        turn(&sym, "pace_after_pronk"),
    ];
    assert!(
        plain_turn.iter().all(|w| w.abs() > 0.1),
        "K10's plain export no longer turns at a zero command ({plain_turn:?}): retire the premise"
    );
    for (name, gait, w) in [
        ("pronk_in_place", "pronk", sym_turn[0]),
        ("pace_in_place", "pace", sym_turn[1]),
    ] {
        let p = phase(&sym, name);
        assert_eq!(p["gait"], gait, "{name}: {p}");
        assert!(w.abs() < 0.05, "{name}: symmetrized yaw rate {w:+.3} rad/s");
        assert!(f(p, "mean_vx").abs() < 0.2, "{name}: in place: {p}");
        assert_eq!(f(p, "damping_fraction"), 0.0);
    }
    // The wrapper makes the policy equivariant, not every gait's limit cycle symmetric: the pace
    // entered from the pronk kept +0.013 to +0.079 rad/s (plain +0.20 to +0.26) in the runs
    // this bound was set from (docs/hal-go1.md). Held to at most half the plain turn.
    assert_eq!(phase(&sym, "pace_after_pronk")["gait"], "pace");
    assert!(
        after[1].abs() < 0.5 * after[0].abs(),
        "pace entered from the pronk: symmetrized {:+.3} against plain {:+.3} rad/s",
        after[1],
        after[0]
    );
}
