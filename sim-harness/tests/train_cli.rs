//! `wtw-sim train` end to end on a tiny configuration: it writes its log, curves, policy and
//! checkpoint; `--resume` continues the iteration count from the checkpoint; the exported policy
//! loads in the core and drives `wtw-sim run`; bad configs fail with a message.

use std::path::Path;
use std::process::Command;

fn wtw_sim(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wtw-sim"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `wtw-sim train --config CONFIG --out OUT --no-eval EXTRA…`.
fn train_no_eval(config: &str, out: &Path, extra: &[&str]) -> (bool, String, String) {
    let mut args = vec![
        "train",
        "--config",
        config,
        "--out",
        out.to_str().unwrap(),
        "--no-eval",
    ];
    args.extend_from_slice(extra);
    wtw_sim(&args)
}

/// `wtw-sim run --policy POLICY --scenario stand --seconds S --json EXTRA…`: its JSON line.
fn run_json(policy: &Path, seconds: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run",
        "--policy",
        policy.to_str().unwrap(),
        "--scenario",
        "stand",
    ];
    args.extend_from_slice(&["--seconds", seconds, "--json"]);
    args.extend_from_slice(extra);
    let (ok, stdout, stderr) = wtw_sim(&args);
    assert!(ok, "{stdout}\n{stderr}");
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

fn tiny_config(dir: &Path, iterations: u64) -> String {
    // The small shape (so the export runs in `wtw-sim run`), few envs, short rollouts.
    let text = format!(
        r#"{{
  "seed": 3,
  "env": {{ "num_envs": 4, "actuator": "pd", "episode_steps": 30 }},
  "commands": {{ "gait_weights": [0.0, 1.0, 0.0, 0.0], "resample_steps": 10 }},
  "network": {{ "history_frames": 5, "actor_hidden": [128, 128, 64],
                "critic_hidden": [16], "adaptation_hidden": [64, 32] }},
  "ppo": {{ "steps_per_env": 8, "epochs": 2, "minibatches": 2 }},
  "run": {{ "max_iterations": {iterations}, "checkpoint_every": 1, "threads": 2 }}
}}"#
    );
    let path = dir.join(format!("tiny-{iterations}.json"));
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

fn log_rows(dir: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn train_writes_everything_resumes_and_exports_a_runnable_policy() {
    let dir = std::env::temp_dir().join(format!("wtw-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("run");
    let out_s = out.to_str().unwrap();

    let (ok, stdout, stderr) =
        wtw_sim(&["train", "--config", &tiny_config(&dir, 2), "--out", out_s]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("| iterations |"), "summary table: {stdout}");
    for f in [
        "log.csv",
        "curves.png",
        "policy.wtwb",
        "checkpoint.json",
        "config.json",
        "summary.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let rows = log_rows(&out);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1][0], 2.0, "iteration column");
    assert_eq!(rows[1][1], 64.0, "2 iterations × 4 envs × 8 steps");
    // Every column is finite but the per-gait scores: NaN for the gaits not trained, and for
    // the trained one (trot) until its first command interval closes (step 10, iteration 2);
    // then a fraction of its maximum.
    let header = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let header: Vec<&str> = header.lines().next().unwrap().split(',').collect();
    for (i, row) in rows.iter().enumerate() {
        for (name, v) in header.iter().zip(row) {
            if !name.starts_with("score_") {
                assert!(v.is_finite(), "{name} = {v}");
            } else if !name.ends_with("_trot") {
                assert!(v.is_nan(), "{name} = {v} for a gait not trained");
            } else if i == rows.len() - 1 {
                assert!((0.0..=1.0).contains(v), "{name} = {v}");
            }
        }
    }
    assert!(header.contains(&"score_contacts_force_trot"), "{header:?}");

    // Seeded determinism: the same config trains to the same bytes.
    let again = dir.join("again");
    let (ok, _, stderr) = train_no_eval(&tiny_config(&dir, 2), &again, &[]);
    assert!(ok, "{stderr}");
    assert!(
        std::fs::read(out.join("policy.wtwb")).unwrap()
            == std::fs::read(again.join("policy.wtwb")).unwrap(),
        "two runs of one seed exported different weights"
    );

    // Resume to 3 iterations: one more row, the counters continue.
    let (ok, stdout, stderr) = wtw_sim(&[
        "train",
        "--config",
        &tiny_config(&dir, 3),
        "--out",
        out_s,
        "--resume",
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    // Without --no-eval the run ends with the harness metrics of its export.
    assert!(stdout.contains("## Trot acceptance"), "{stdout}");
    // ... at the condition the export trained under (the tiny config: PD, the reference's 30 ms).
    assert!(
        stdout.contains("actuator Pd, action delay 30 ms"),
        "{stdout}"
    );
    assert!(out.join("eval/eval.md").exists() && out.join("eval/behaviour.csv").exists());
    // ... with the turning table: one row per evaluated gait and yaw-rate command.
    assert!(stdout.contains("## Yaw-rate command"), "{stdout}");
    let yaw = std::fs::read_to_string(out.join("eval/yaw.csv")).unwrap();
    assert_eq!(yaw.lines().count(), 1 + 4, "{yaw}");
    assert!(yaw.lines().skip(1).all(|l| l.starts_with("trot,")), "{yaw}");
    // ... and clips of the key scenarios to watch.
    for clip in ["video_trot.gif", "video_platforms.gif"] {
        let (w, h, frames) = wtw_sim::video::read_gif(&out.join("eval").join(clip)).unwrap();
        assert_eq!(
            (w, h, frames.len()),
            (320, 240, 100),
            "{clip}: 4 s at 25 fps"
        );
    }
    let rows = log_rows(&out);
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[2][0], 3.0);
    assert_eq!(rows[2][1], 96.0);

    // Resume equivalence: 2 + 1 iterations give the bytes of 3 straight (the checkpoint holds
    // the environments too: physics, controllers, episodes, generators).
    let straight = dir.join("straight3");
    let (ok, _, stderr) = train_no_eval(&tiny_config(&dir, 3), &straight, &[]);
    assert!(ok, "{stderr}");
    assert!(
        std::fs::read(out.join("policy.wtwb")).unwrap()
            == std::fs::read(straight.join("policy.wtwb")).unwrap(),
        "2 + 1 resumed iterations exported other weights than 3 straight"
    );
    assert!(out.join("checkpoint/envs.bin").exists());
    // Another seed trains to other weights (the seed reaches the initialisation).
    let seed4 = dir.join("tiny-2-seed4.json");
    std::fs::write(
        &seed4,
        std::fs::read_to_string(tiny_config(&dir, 2))
            .unwrap()
            .replace("\"seed\": 3", "\"seed\": 4"),
    )
    .unwrap();
    let other = dir.join("seed4");
    let (ok, _, stderr) = train_no_eval(seed4.to_str().unwrap(), &other, &[]);
    assert!(ok, "{stderr}");
    assert!(
        std::fs::read(other.join("policy.wtwb")).unwrap()
            != std::fs::read(again.join("policy.wtwb")).unwrap(),
        "seeds 3 and 4 exported the same weights"
    );

    // The exported policy drives the Go1 through the core controller.
    let policy = out.join("policy.wtwb");
    let last = run_json(&policy, "1", &[]);
    assert!(
        last["controller_us_p50"].as_f64().unwrap() > 0.0,
        "the network ran: {last}"
    );
    // The export says what it trained under (the tiny config: PD, the reference's 30 ms), and
    // a run without flags simulates exactly that; a flag still wins.
    let file = wtw_core::weights::owned::OwnedTensors::from_file(&policy).unwrap();
    let trained = wtw_sim::policy::TrainingCondition::from_tensors(&file).unwrap();
    assert_eq!(
        trained,
        Some(wtw_sim::policy::TrainingCondition {
            action_delay_s: 0.03,
            actuator: wtw_sim::actuator::ActuatorModel::Pd
        })
    );
    assert_eq!(last["action_delay_s"].as_f64(), Some(0.03), "{last}");
    assert_eq!(last["actuator"].as_str(), Some("pd"), "{last}");
    let last = run_json(
        &policy,
        "0.2",
        &["--action-delay-ms", "0", "--actuator", "net"],
    );
    assert_eq!(last["action_delay_s"].as_f64(), Some(0.0), "{last}");
    assert_eq!(last["actuator"].as_str(), Some("net"), "{last}");

    // A changed config is refused on resume; a bad one is refused at once.
    let changed = tiny_config(&dir, 3).replace("tiny-3", "tiny-3b");
    let text = std::fs::read_to_string(tiny_config(&dir, 3))
        .unwrap()
        .replace("\"seed\": 3", "\"seed\": 4");
    std::fs::write(&changed, text).unwrap();
    let (ok, _, stderr) = wtw_sim(&["train", "--config", &changed, "--out", out_s, "--resume"]);
    assert!(
        !ok && stderr.contains("differs from the checkpoint"),
        "{stderr}"
    );
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{ "network": { "history_frames": 7 } }"#).unwrap();
    let (ok, _, stderr) = wtw_sim(&["train", "--config", bad.to_str().unwrap(), "--out", out_s]);
    assert!(!ok && stderr.contains("history_frames"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_embedded_default_policy_loads_and_runs() {
    let (ok, stdout, stderr) = wtw_sim(&["run", "--scenario", "stand", "--seconds", "1", "--json"]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("policy default"), "{stdout}");
    // The default policy's file carries its training condition (its folder's config.json says
    // which), and the run took it.
    let config: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
                .join(wtw_core::default_policy::SOURCE)
                .join("config.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let last: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(
        last["action_delay_s"], config["env"]["action_delay_s"],
        "{last}"
    );
    assert_eq!(last["actuator"], config["env"]["actuator"], "{last}");
}

/// `ppo.overlap` (the next rollout during the update, one update old): runs, logs its iterations
/// as overlapped (all but the last), is deterministic across runs, and learns something else
/// than the sequential run (the rollouts act with other parameters).
#[test]
fn overlapped_training_is_deterministic_and_differs_from_sequential() {
    let dir = std::env::temp_dir().join(format!("wtw-train-overlap-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sequential = tiny_config(&dir, 3);
    let text = std::fs::read_to_string(&sequential).unwrap().replace(
        r#""minibatches": 2 }"#,
        r#""minibatches": 2, "overlap": true }"#,
    );
    assert!(text.contains("overlap"));
    let overlapped = dir.join("overlap.json");
    std::fs::write(&overlapped, text).unwrap();
    let train = |config: &str, name: &str| {
        let out = dir.join(name);
        let (ok, _, stderr) = train_no_eval(config, &out, &[]);
        assert!(ok, "{stderr}");
        out
    };
    let a = train(overlapped.to_str().unwrap(), "a");
    let b = train(overlapped.to_str().unwrap(), "b");
    let s = train(&sequential, "s");
    let weights = |d: &Path| std::fs::read(d.join("policy.wtwb")).unwrap();
    assert_eq!(weights(&a), weights(&b), "overlapped runs differ");
    assert_ne!(weights(&a), weights(&s), "overlap changed nothing");
    let header = std::fs::read_to_string(a.join("log.csv")).unwrap();
    let columns: Vec<&str> = header.lines().next().unwrap().split(',').collect();
    let col = columns.iter().position(|c| *c == "overlapped").unwrap();
    let flags: Vec<f64> = log_rows(&a).iter().map(|r| r[col]).collect();
    assert_eq!(flags, vec![1.0, 1.0, 0.0]);
    let seq_flags: Vec<f64> = log_rows(&s).iter().map(|r| r[col]).collect();
    assert_eq!(seq_flags, vec![0.0; 3]);
}

/// `--init-from`: a new run (here with another vy range, what a campaign stage changes) starts
/// from another run's parameters — it learns something else than the same config from scratch,
/// records where it started — and refuses a run with other network settings or with `--resume`.
#[test]
fn init_from_starts_a_new_stage_from_another_runs_parameters() {
    let dir = std::env::temp_dir().join(format!("wtw-train-init-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let first = dir.join("stage1");
    let (ok, _, stderr) = train_no_eval(&tiny_config(&dir, 2), &first, &[]);
    assert!(ok, "{stderr}");
    // Stage 2: another command range, same network.
    let stage2 = dir.join("stage2.json");
    let text = std::fs::read_to_string(tiny_config(&dir, 1))
        .unwrap()
        .replace(
            "\"resample_steps\": 10",
            "\"resample_steps\": 10, \"vy\": [-0.1, 0.1]",
        );
    std::fs::write(&stage2, text).unwrap();
    let (from, fresh) = (dir.join("from"), dir.join("fresh"));
    let (ok, _, stderr) = train_no_eval(
        stage2.to_str().unwrap(),
        &from,
        &["--init-from", first.to_str().unwrap()],
    );
    assert!(ok, "{stderr}");
    let (ok, _, stderr) = train_no_eval(stage2.to_str().unwrap(), &fresh, &[]);
    assert!(ok, "{stderr}");
    let weights = |d: &Path| std::fs::read(d.join("policy.wtwb")).unwrap();
    assert!(
        weights(&from) != weights(&fresh),
        "--init-from changed nothing"
    );
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(from.join("checkpoint.json")).unwrap())
            .unwrap();
    let note = state["init_from"].as_str().unwrap_or_default();
    assert!(
        note.contains("stage1") && note.contains("iteration 2"),
        "{state}"
    );
    assert_eq!(state["iteration"], 1, "counters start over");
    // Another network is refused, and so is mixing with --resume.
    let other = dir.join("other.json");
    let text = std::fs::read_to_string(&stage2)
        .unwrap()
        .replace("\"critic_hidden\": [16]", "\"critic_hidden\": [32]");
    std::fs::write(&other, text).unwrap();
    let (ok, _, stderr) = train_no_eval(
        other.to_str().unwrap(),
        &dir.join("x"),
        &["--init-from", first.to_str().unwrap()],
    );
    assert!(
        !ok && stderr.contains("network settings differ"),
        "{stderr}"
    );
    let (ok, _, stderr) = train_no_eval(
        stage2.to_str().unwrap(),
        &from,
        &["--init-from", first.to_str().unwrap(), "--resume"],
    );
    assert!(!ok && stderr.contains("exclude each other"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Kickstarting: a run with a teacher for its gait logs a non-zero distillation loss every
/// iteration and ends elsewhere than the same run without one; a teacher with other network
/// settings, or a missing one, is refused by name.
#[test]
fn kickstart_trains_towards_a_teacher_and_refuses_a_bad_one() {
    let dir = std::env::temp_dir().join(format!("wtw-train-kick-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let teacher = dir.join("teacher");
    let (ok, _, stderr) = train_no_eval(&tiny_config(&dir, 2), &teacher, &[]);
    assert!(ok, "{stderr}");
    let with_teacher = |name: &str, teacher_dir: &str, text_edit: &dyn Fn(String) -> String| {
        let path = dir.join(format!("{name}.json"));
        let text = std::fs::read_to_string(tiny_config(&dir, 3)).unwrap().replace(
            "\"run\":",
            &format!(
                "\"kickstart\": {{ \"teachers\": [\"\", \"{teacher_dir}\", \"\", \"\"], \"coef\": 1.0 }},\n  \"run\":"
            ),
        );
        std::fs::write(&path, text_edit(text)).unwrap();
        path.to_str().unwrap().to_string()
    };
    let kicked = dir.join("kicked");
    let (ok, _, stderr) = train_no_eval(
        &with_teacher("kick", teacher.to_str().unwrap(), &|t| t),
        &kicked,
        &[],
    );
    assert!(ok, "{stderr}");
    assert!(stderr.contains("kickstart teacher for trot"), "{stderr}");
    let header = std::fs::read_to_string(kicked.join("log.csv")).unwrap();
    let column = header
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "kickstart_loss")
        .expect("kickstart_loss column");
    let rows = log_rows(&kicked);
    assert_eq!(rows.len(), 3);
    assert!(
        rows.iter().all(|r| r[column] > 0.0),
        "kickstart loss per iteration: {:?}",
        rows.iter().map(|r| r[column]).collect::<Vec<_>>()
    );
    let plain = dir.join("plain");
    let (ok, _, stderr) = train_no_eval(&tiny_config(&dir, 3), &plain, &[]);
    assert!(ok, "{stderr}");
    assert!(log_rows(&plain).iter().all(|r| r[column] == 0.0));
    let weights = |d: &Path| std::fs::read(d.join("policy.wtwb")).unwrap();
    assert!(
        weights(&kicked) != weights(&plain),
        "the teacher changed nothing"
    );

    let other_net = with_teacher("other", teacher.to_str().unwrap(), &|t| {
        t.replace("\"critic_hidden\": [16]", "\"critic_hidden\": [32]")
    });
    let (ok, _, stderr) = train_no_eval(&other_net, &dir.join("x"), &[]);
    assert!(
        !ok && stderr.contains("kickstart teacher") && stderr.contains("network settings differ"),
        "{stderr}"
    );
    let missing = dir.join("no-such-run");
    let (ok, _, stderr) = train_no_eval(
        &with_teacher("missing", missing.to_str().unwrap(), &|t| t),
        &dir.join("y"),
        &[],
    );
    assert!(!ok && stderr.contains("kickstart teacher"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `kickstart.teacher_acts` end to end, at `kickstart.coef` 0: the flown rollout is the
/// teacher's (lifted, so that it differs from any fresh network's near-zero means): a student
/// flying it scores (in its first rollout) what the teacher scores flying it, and not what the
/// student scores itself; without a pinned learning rate the config is refused.
#[test]
fn flying_the_teacher_scores_the_teacher_not_the_student() {
    let dir = std::env::temp_dir().join(format!("wtw-train-fly-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (teacher, student) = (dir.join("teacher"), dir.join("student"));
    let (ok, _, stderr) = train_no_eval(&tiny_config(&dir, 2), &teacher, &[]);
    assert!(ok, "{stderr}");
    let other_seed = dir.join("student.json");
    let text = std::fs::read_to_string(tiny_config(&dir, 2)).unwrap();
    std::fs::write(&other_seed, text.replace("\"seed\": 3", "\"seed\": 9")).unwrap();
    let (ok, _, stderr) = train_no_eval(other_seed.to_str().unwrap(), &student, &[]);
    assert!(ok, "{stderr}");
    // Frozen: the learning rates pinned, the teacher's loss weight 0.
    let frozen = |name: &str, kickstart: &str| {
        let path = dir.join(format!("{name}.json"));
        let text = std::fs::read_to_string(tiny_config(&dir, 1)).unwrap().replace(
            "\"ppo\": {",
            &format!(
                "{kickstart}\"ppo\": {{ \"learning_rate\": 1e-5, \"lr_bounds\": [1e-5, 1e-5], \"adaptation_lr\": 1e-5,"
            ),
        );
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let t = teacher.to_str().unwrap();
    let flying = format!(
        "\"kickstart\": {{ \"teachers\": [\"\", \"{t}\", \"\", \"\"], \"coef\": 0.0, \"teacher_acts\": true, \"swing_lift\": [2.0, 0.0, 0.0] }},\n  "
    );
    let reward = |cfg: &str, init: &Path, out: &str| {
        let out = dir.join(out);
        let (ok, _, stderr) = train_no_eval(cfg, &out, &["--init-from", init.to_str().unwrap()]);
        assert!(ok, "{stderr}");
        let header = std::fs::read_to_string(out.join("log.csv")).unwrap();
        let header = header.lines().next().unwrap().split(',');
        let column = header.clone().position(|h| h == "reward_per_step").unwrap();
        log_rows(&out)[0][column]
    };
    let teacher_flying = reward(&frozen("self", &flying), &teacher, "a");
    let student_itself = reward(&frozen("plain", ""), &student, "b");
    let student_flying = reward(&frozen("fly", &flying), &student, "c");
    assert!(
        (student_flying - teacher_flying).abs() <= 2e-2 * teacher_flying.abs().max(1e-6),
        "the student flying the teacher: {student_flying}, the teacher flying it: {teacher_flying}"
    );
    assert!(
        (student_itself - student_flying).abs() > 0.2 * student_flying.abs(),
        "the student scores alike flying itself and the teacher ({student_itself} / {student_flying})"
    );
    // Unpinned, the flown rollout would train the student off-policy: refused.
    let unpinned = dir.join("unpinned.json");
    let text = std::fs::read_to_string(tiny_config(&dir, 1))
        .unwrap()
        .replace("\"run\":", &format!("{flying}\"run\":"));
    std::fs::write(&unpinned, text).unwrap();
    let (ok, _, stderr) = train_no_eval(unpinned.to_str().unwrap(), &dir.join("d"), &[]);
    assert!(
        !ok && stderr.contains("teacher_acts is a diagnostic"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `network.estimate_body_velocity` end to end: a 15-frame run without the estimate is
/// continued with it (`--init-from` widens the networks and says so), trains, resumes, and
/// exports a policy the core loads as the velocity-estimating shape, whose estimate
/// `wtw-sim run` scores against the simulator's velocity; the plain export reports none.
#[test]
fn a_velocity_estimating_run_widens_trains_and_exports_a_runnable_policy() {
    let dir = std::env::temp_dir().join(format!("wtw-train-vel-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let fifteen = |name: &str, velocity: bool, iterations: u64| {
        let text = std::fs::read_to_string(tiny_config(&dir, iterations))
            .unwrap()
            .replace("\"history_frames\": 5", "\"history_frames\": 15")
            .replace(
                "\"adaptation_hidden\": [64, 32]",
                &format!("\"adaptation_hidden\": [64, 32], \"estimate_body_velocity\": {velocity}"),
            );
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let plain = dir.join("plain");
    let (ok, _, stderr) = train_no_eval(&fifteen("plain.json", false, 1), &plain, &[]);
    assert!(ok, "{stderr}");
    let velocity = dir.join("velocity");
    let velocity_config = fifteen("velocity.json", true, 2);
    let (ok, _, stderr) = train_no_eval(
        &velocity_config,
        &velocity,
        &["--init-from", plain.to_str().unwrap()],
    );
    assert!(ok, "{stderr}");
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(velocity.join("checkpoint.json")).unwrap())
            .unwrap();
    assert!(
        state["init_from"]
            .as_str()
            .unwrap_or_default()
            .contains("widened"),
        "{state}"
    );
    let more = fifteen("velocity-3.json", true, 3);
    let (ok, _, stderr) = train_no_eval(&more, &velocity, &["--resume"]);
    assert!(ok, "{stderr}");
    let blob = std::fs::read(velocity.join("policy.wtwb")).unwrap();
    let tensors = wtw_core::weights::blob::Blob::parse(&blob).unwrap();
    let policy = wtw_core::policy::AnyShape::load_modules(&tensors, &tensors).unwrap();
    assert!(policy.estimates_velocity(), "{policy:?}");
    let run = run_json(&velocity.join("policy.wtwb"), "1", &[]);
    let rms = run["velocity_estimate_rms_m_s"]
        .as_f64()
        .expect("a velocity-estimating policy's run scores its estimate");
    assert!(rms.is_finite() && rms >= 0.0, "{rms}");
    assert_eq!(
        run["mean_velocity_estimate"].as_array().map(Vec::len),
        Some(2),
        "{run}"
    );
    let plain_run = run_json(&plain.join("policy.wtwb"), "1", &[]);
    assert!(plain_run["velocity_estimate_rms_m_s"].is_null());
    assert!(plain_run["mean_velocity_estimate"].is_null());
    let _ = std::fs::remove_dir_all(&dir);
}
