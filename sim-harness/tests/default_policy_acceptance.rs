//! Acceptance of the embedded default policy, so that a regression of it fails CI: the runs its
//! folder's `acceptance.json` lists (gait, speed, frequency), each asserting survival, a band on
//! the mean forward speed, the measured step frequency within 5 % of the command (or the run's
//! own `step_hz_tolerance`), an r_cf floor and, where a run has a `yaw_rate` band (a turning
//! run, or a zero-command run guarding the drift), the measured yaw rate in it — at the
//! condition the policy file says it was trained under and run as the file is marked (plain or
//! symmetrized) — and the built-in scenarios it lists under `scenarios` (the gait-switching
//! sequences) without a fall. The first default (`policies/go1-trot-small`), the earlier
//! defaults (legs K2, K5 and K10) and the campaign's other exports (`policies/go1-gaits`, the
//! symmetric line's `policies/go1-gaits-sym`, the kickstarted line's `policies/go1-gaits-kick`)
//! are held to their own `acceptance.json` the same way, so a change that breaks their gaits
//! fails CI too.

use serde::Deserialize;
use std::path::{Path, PathBuf};
use wtw_core::symmetry::Inference;
use wtw_sim::policy::PolicySpec;
use wtw_sim::runner::{run, RunConfig};
use wtw_sim::scenario::{CommandPatch, Scenario};

#[derive(Deserialize)]
struct Acceptance {
    seconds: f64,
    runs: Vec<Run>,
    /// Built-in scenarios (`wtw-sim scenarios`) run whole, each in every seed of
    /// `scenario_seeds`, that must end without a fall: issue 12's gait switches (figure2 in
    /// place and while walking, leap, dance, demo).
    #[serde(default)]
    scenarios: Vec<String>,
    /// Seeds of the scenario runs (absent: seed 0 only). A seed other than 0 starts the robot
    /// perturbed; one seed let exports that fall in a third of the seeds pass (docs/training.md,
    /// "Legs K20–K22").
    #[serde(default = "seed_zero")]
    scenario_seeds: Vec<u64>,
}

fn seed_zero() -> Vec<u64> {
    vec![0]
}

#[derive(Deserialize)]
struct Run {
    gait: String,
    vx: f32,
    freq: f32,
    mean_vx: [f64; 2],
    r_cf_min: f64,
    /// Allowed |measured − commanded| step frequency, as a fraction of the command.
    #[serde(default = "five_percent")]
    step_hz_tolerance: f64,
    /// Yaw-rate command [rad/s] (0 when absent).
    #[serde(default)]
    yaw: f32,
    /// Band on the measured mean yaw rate [rad/s], where the folder guards turning (or, at a zero
    /// command, the drift).
    #[serde(default)]
    yaw_rate: Option<[f64; 2]>,
}

fn five_percent() -> f64 {
    0.05
}

fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

#[test]
fn the_source_folder_holds_these_bytes() {
    let file = std::fs::read(
        repo()
            .join(wtw_core::default_policy::SOURCE)
            .join("policy.wtwb"),
    )
    .unwrap();
    assert!(
        file == wtw_core::default_policy::wtwb(),
        "default_policy::SOURCE names another folder"
    );
}

#[test]
fn the_default_policy_passes_its_acceptance_runs() {
    check(
        &repo().join(wtw_core::default_policy::SOURCE),
        &PolicySpec::parse("default", None).unwrap(),
    );
}

/// The first default (`policies/go1-trot-small`, trot only, PD at 20 ms) stays guarded: it is
/// the 5-frame shape's fixture and the `--symmetrize` test's policy.
#[test]
fn the_first_default_trot_small_passes_its_acceptance_runs() {
    check_export("policies/go1-trot-small");
}

/// Leg K10's 600 (`policies/go1-gaits-k10`: the default before K30, run as trained) stays
/// guarded the same way: its four gaits, its three turning runs and its five gait-switching
/// scenarios in seeds 0–2.
#[test]
fn the_k10_campaign_export_passes_its_acceptance_runs() {
    check_export("policies/go1-gaits-k10");
}

/// Leg K2 (`policies/go1-gaits-k2`: kickstarted with a teacher per gait; the default before
/// K5) is held to its own bands the same way: all four gaits on the clock, and its
/// gait-switching scenarios.
#[test]
fn the_four_teacher_campaign_export_passes_its_acceptance_runs() {
    check_export("policies/go1-gaits-k2");
}

/// Leg K5 (`policies/go1-gaits-k5`: the bound's teacher alone at 0.05; the default before
/// K10) stays guarded the same way: all four gaits on the clock, and its five gait-switching
/// scenarios.
#[test]
fn the_bound_teacher_campaign_export_passes_its_acceptance_runs() {
    check_export("policies/go1-gaits-k5");
}

#[test]
fn the_multi_gait_campaign_export_passes_its_acceptance_runs() {
    check_export("policies/go1-gaits");
}

/// The symmetric campaign line (`policies/go1-gaits-sym`, legs 7–8b: mirror rows with the
/// symmetry loss, the action-mean bound) is held to its own bands the same way.
#[test]
fn the_symmetric_campaign_export_passes_its_acceptance_runs() {
    check_export("policies/go1-gaits-sym");
}

/// The kickstarted line (`policies/go1-gaits-kick`, leg K1: the symmetric line taught trot and
/// pronk by one-gait teachers) is held to its own bands the same way.
#[test]
fn the_kickstarted_campaign_export_passes_its_acceptance_runs() {
    check_export("policies/go1-gaits-kick");
}

/// `--symmetrize` (docs/results.md, "Symmetrized inference"): the trot-small policy's yaw drift
/// at a zero command (+0.06 rad/s measured) is gone once it runs mirror-equivariant, and it still
/// trots; without the wrapper the drift is there, so the test would notice a wrapper that does
/// nothing. (trot-small, the first default, because it drifts: the mirror-trained campaign
/// exports drift much less to begin with.)
#[test]
fn the_symmetrized_trot_small_policy_does_not_drift_in_yaw() {
    let file = repo().join("policies/go1-trot-small/policy.wtwb");
    let sym = symmetrize_removes_the_yaw_drift(&file, "trot", 0.03, 0.015);
    assert!(sym.survival == 1.0 && sym.r_cf > 0.8 && (sym.step_frequency_hz - 3.0).abs() < 0.15);
}

/// The same wrapper on leg K10's 600, the default before K30 (docs/results.md, "Symmetrized
/// inference"): pronk and pace turn at a zero command (~0.2 rad/s), and symmetrized they do not,
/// still on the clock and standing. (K10's, because the premise needs a plain policy that turns
/// faster than 0.1 rad/s, and the default since K30 turns at 0.095 pronking and 0.036 pacing;
/// the default's own zero-command yaw rate is held by its acceptance runs.)
#[test]
fn the_symmetrized_k10_export_does_not_turn_at_a_zero_command() {
    let file = repo().join("policies/go1-gaits-k10/policy.wtwb");
    for gait in ["pronk", "pace"] {
        let sym = symmetrize_removes_the_yaw_drift(&file, gait, 0.1, 0.05);
        assert!(sym.survival == 1.0 && sym.r_cf > 0.8, "{gait}: {sym:?}");
    }
}

/// At a zero command, `file`'s plain `gait` turns faster than `plain_min` rad/s (the premise)
/// and its symmetrized one slower than `sym_max`; returns the symmetrized run's metrics.
fn symmetrize_removes_the_yaw_drift(
    file: &Path,
    gait: &str,
    plain_min: f64,
    sym_max: f64,
) -> wtw_sim::metrics::Metrics {
    let plain = zero_command_run(file, gait, Inference::AsTrained);
    let sym = zero_command_run(file, gait, Inference::Symmetrized);
    eprintln!(
        "{gait} yaw rate at zero command: {:+.4} plain, {:+.4} symmetrized (r_cf {:.3} / {:.3})",
        plain.mean_yaw_rate, sym.mean_yaw_rate, plain.r_cf, sym.r_cf
    );
    assert!(
        plain.mean_yaw_rate.abs() > plain_min,
        "{gait}: the plain policy no longer turns: retire this test's premise"
    );
    assert!(
        sym.mean_yaw_rate.abs() < sym_max,
        "{gait}: symmetrized yaw rate {}",
        sym.mean_yaw_rate
    );
    sym
}

/// `file`'s built-in `gait` scenario at a zero command, 10 s, seed 0, at its training
/// condition, as trained or symmetrized (whatever the file says).
fn zero_command_run(file: &Path, gait: &str, inference: Inference) -> wtw_sim::metrics::Metrics {
    let spec = PolicySpec::parse(file.to_str().unwrap(), None)
        .unwrap()
        .symmetrized(Some(inference));
    let mut cfg = RunConfig::new(Scenario::load(gait).unwrap())
        .at_training_condition(spec.trained().unwrap());
    cfg.seconds = Some(10.0);
    cfg.overrides = CommandPatch {
        vx: Some(0.0),
        ..CommandPatch::default()
    };
    run(spec.policy().unwrap(), &cfg).unwrap().metrics
}

/// A campaign folder's `policy.wtwb` held to the folder's `acceptance.json`.
fn check_export(folder: &str) {
    let folder = repo().join(folder);
    let spec = PolicySpec::parse(folder.join("policy.wtwb").to_str().unwrap(), None).unwrap();
    check(&folder, &spec);
}

/// Runs `folder/acceptance.json` on `spec` at its training condition; fails listing every miss.
fn check(folder: &std::path::Path, spec: &PolicySpec) {
    let path = folder.join("acceptance.json");
    let acceptance: Acceptance =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert!(!acceptance.runs.is_empty());
    let trained = spec
        .trained()
        .expect("the policy file names its training condition");
    let mut failures = Vec::new();
    for r in &acceptance.runs {
        let mut cfg =
            RunConfig::new(Scenario::load("trot").unwrap()).at_training_condition(trained);
        cfg.seconds = Some(acceptance.seconds);
        cfg.overrides = CommandPatch {
            gait: Some(wtw_core::gait::GaitPreset::from_name(&r.gait).unwrap()),
            vx: Some(r.vx),
            yaw: Some(r.yaw),
            freq: Some(r.freq),
            ..CommandPatch::default()
        };
        let m = run(spec.policy().unwrap(), &cfg).unwrap().metrics;
        let label = format!("{} vx {} yaw {} at {} Hz", r.gait, r.vx, r.yaw, r.freq);
        eprintln!(
            "{label}: survival {:.3}, mean vx {:.3}, yaw rate {:.3}, step {:.3} Hz, r_cf {:.3}",
            m.survival, m.mean_vx, m.mean_yaw_rate, m.step_frequency_hz, m.r_cf
        );
        if let Some(band) = r.yaw_rate {
            if !(band[0]..=band[1]).contains(&m.mean_yaw_rate) {
                failures.push(format!(
                    "{label}: mean yaw rate {:.3} outside {band:?}",
                    m.mean_yaw_rate
                ));
            }
        }
        if m.survival < 1.0 {
            failures.push(format!("{label}: survival {}", m.survival));
        }
        if !(r.mean_vx[0]..=r.mean_vx[1]).contains(&m.mean_vx) {
            failures.push(format!(
                "{label}: mean vx {:.3} outside {:?}",
                m.mean_vx, r.mean_vx
            ));
        }
        let f = f64::from(r.freq);
        if (m.step_frequency_hz - f).abs() > r.step_hz_tolerance * f {
            failures.push(format!(
                "{label}: step frequency {:.3} Hz (tolerance {} %)",
                m.step_frequency_hz,
                r.step_hz_tolerance * 100.0
            ));
        }
        if m.r_cf < r.r_cf_min {
            failures.push(format!("{label}: r_cf {:.3} below {}", m.r_cf, r.r_cf_min));
        }
    }
    for name in &acceptance.scenarios {
        for &seed in &acceptance.scenario_seeds {
            let mut cfg = RunConfig::new(Scenario::load(name).unwrap());
            cfg.actuator = trained.actuator;
            // As `wtw-sim run`: the scenario's own latency if it sets one, else the training
            // delay.
            cfg.policy_delay_s = Some(trained.action_delay_s);
            cfg.seed = seed;
            let m = run(spec.policy().unwrap(), &cfg).unwrap().metrics;
            eprintln!(
                "scenario {name}, seed {seed}: survival {:.3}, mean vx {:.3}, r_cf {:.3}",
                m.survival, m.mean_vx, m.r_cf
            );
            if m.survival < 1.0 {
                failures.push(format!(
                    "scenario {name}, seed {seed}: survival {:.3}",
                    m.survival
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{}: acceptance failed:\n{}",
        path.display(),
        failures.join("\n")
    );
}
