//! `wtw-sim eval`: the paper's evaluation for any policy — the robustness table (per gait, flat
//! and random platforms, mean ± std over seeds), the power table (per gait, speed, frequency and
//! body height) and velocity-tracking heat maps over (vx, yaw-rate) commands. Markdown, CSV, PNG.

use crate::actuator::ActuatorModel;
use crate::gait_goals::GoalMeasurements;
use crate::metrics::Metrics;
use crate::model::{Platforms, Terrain};
use crate::policy::Go1Policy;
use crate::runner::{run, RunConfig};
use crate::scenario::{CommandPatch, Scenario};
use std::fmt::Write as _;
use std::path::Path;

/// Sweep sizes; the defaults follow the paper's tables at a size that runs in minutes.
#[derive(Clone, Debug)]
pub struct EvalConfig {
    pub seeds: u64,
    pub seconds: f64,
    pub gaits: Vec<String>,
    pub speeds: Vec<f32>,
    pub frequencies: Vec<f32>,
    pub heights: Vec<f32>,
    pub heat_vx: Vec<f32>,
    pub heat_yaw: Vec<f32>,
    pub actuator: ActuatorModel,
    /// Action delay of every run but the latency sweep [s].
    pub action_delay_s: f64,
    /// Length of the trot acceptance runs (vx 0, 0.5, 1.0) [s].
    pub acceptance_seconds: f64,
    pub footswing_heights: Vec<f32>,
    /// Yaw-rate commands of the turning table (each gait at vx 0.5) [rad/s].
    pub yaw_commands: Vec<f32>,
    /// Body-height commands of the goals' height sweep (trot, vx 0.5) [m].
    pub goal_heights: Vec<f32>,
    /// Also render the key scenarios (one flat clip per gait, the platforms course) to GIFs
    /// in the output folder, `video_seconds` each.
    pub videos: bool,
    pub video_seconds: f64,
    /// The physics model every run uses (default: the full one).
    pub physics: crate::model::PhysicsModel,
}

impl EvalConfig {
    /// The defaults at the condition a policy file says it was trained under (actuator, action
    /// delay); a file that does not say gets PD and no delay.
    pub fn at(trained: Option<crate::policy::TrainingCondition>) -> Self {
        let mut cfg = EvalConfig::default();
        if let Some(t) = trained {
            cfg.actuator = t.actuator;
            cfg.action_delay_s = t.action_delay_s;
        }
        cfg
    }
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            seeds: 3,
            seconds: 10.0,
            gaits: ["trot", "pronk", "pace", "bound"]
                .map(String::from)
                .to_vec(),
            speeds: vec![0.0, 0.5, 1.0, 1.5, 2.0],
            frequencies: vec![2.0, 3.0, 4.0],
            heights: vec![-0.1, 0.0, 0.1],
            heat_vx: vec![-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0],
            heat_yaw: vec![-2.0, -1.0, 0.0, 1.0, 2.0],
            actuator: ActuatorModel::Pd,
            action_delay_s: 0.0,
            acceptance_seconds: 20.0,
            footswing_heights: vec![0.04, 0.08, 0.12, 0.16, 0.20],
            yaw_commands: vec![-1.0, -0.5, 0.5, 1.0],
            goal_heights: vec![-0.15, -0.10, -0.05, 0.0, 0.05, 0.10],
            videos: false,
            video_seconds: 6.0,
            physics: crate::model::PhysicsModel::Full,
        }
    }
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt())
}

fn one_run(
    policy: Go1Policy<'_>,
    cfg: &EvalConfig,
    terrain: &Terrain,
    patch: CommandPatch,
    seed: u64,
) -> Result<Metrics, String> {
    one_run_with_latency(policy, cfg, terrain, patch, seed, cfg.action_delay_s, 0.0)
}

/// One `behaviour.csv` row: table, command, then the eight means of [`behaviour_tables`].
fn csv_row(csv: &mut String, table: &str, command: &str, v: &[f64]) {
    let values: Vec<String> = v.iter().map(|x| format!("{x:.5}")).collect();
    let _ = writeln!(csv, "{table},{command},{}", values.join(","));
}

/// The paper's flat-ground trot figures (r_vx, r_wz, r_cf, r_cv, survival).
pub const PAPER_TROT_FLAT: [f64; 5] = [0.95, 0.89, 0.97, 0.98, 1.00];

/// The commanded-behaviour tables: trot for `acceptance_seconds` at vx 0, 0.5, 1.0 (mean over
/// seeds, with the ratio to the paper's figures), then frequency and footswing following.
fn behaviour_tables(
    policy: Go1Policy<'_>,
    cfg: &EvalConfig,
    goals: &mut GoalMeasurements,
    progress: &dyn Fn(&str),
) -> Result<(String, String), String> {
    let mut md = String::new();
    let mut csv =
        String::from("table,command,survival,r_vx,r_wz,r_cf,r_cv,mean_vx,step_hz,apex_m\n");
    let long = EvalConfig {
        seconds: cfg.acceptance_seconds,
        ..cfg.clone()
    };
    let trot = |vx: f32, freq: f32, footswing: Option<f32>| CommandPatch {
        gait: Some(wtw_core::gait::GaitPreset::Trot),
        vx: Some(vx),
        freq: Some(freq),
        footswing,
        ..CommandPatch::default()
    };
    let mean_over_seeds = |c: &EvalConfig, patch: &CommandPatch| -> Result<Vec<f64>, String> {
        let mut sums = vec![0.0; 8];
        for seed in 0..c.seeds.max(1) {
            let m = one_run(policy, c, &Terrain::default(), *patch, seed)?;
            let v = [
                m.survival,
                m.r_vx,
                m.r_wz,
                m.r_cf,
                m.r_cv,
                m.mean_vx,
                m.step_frequency_hz,
                m.swing_apex_m,
            ];
            for (s, x) in sums.iter_mut().zip(v) {
                *s += x / c.seeds.max(1) as f64;
            }
        }
        Ok(sums)
    };
    let _ = writeln!(
        md,
        "## Trot acceptance ({} s, flat, 3 Hz, mean over seeds)\n",
        cfg.acceptance_seconds
    );
    let _ = writeln!(md, "| vx cmd | survival | mean vx | r_vx | r_wz | r_cf | r_cv | r_vx…r_cv, survival as × paper |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    for vx in [0.0f32, 0.5, 1.0] {
        progress(&format!("acceptance: trot vx {vx}"));
        let v = mean_over_seeds(&long, &trot(vx, 3.0, None))?;
        let ours = [v[1], v[2], v[3], v[4], v[0]];
        let ratios: Vec<String> = ours
            .iter()
            .zip(PAPER_TROT_FLAT)
            .map(|(o, p)| format!("{:.2}", o / p))
            .collect();
        let _ = writeln!(
            md,
            "| {vx} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {} |",
            v[0],
            v[5],
            v[1],
            v[2],
            v[3],
            v[4],
            ratios.join(" / ")
        );
        csv_row(&mut csv, "acceptance", &format!("vx={vx}"), &v);
    }
    let p = PAPER_TROT_FLAT;
    let _ = writeln!(
        md,
        "| paper (trot, flat) | {:.2} | – | {:.2} | {:.2} | {:.2} | {:.2} | 1 |",
        p[4], p[0], p[1], p[2], p[3]
    );

    let _ = writeln!(
        md,
        "\n## Frequency command (trot, vx 0.5 m/s, mean over seeds)\n"
    );
    let _ = writeln!(
        md,
        "| f cmd [Hz] | measured steps/s per foot | r_cf | r_cv | survival |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    for &f in &cfg.frequencies {
        progress(&format!("frequency {f} Hz"));
        let v = mean_over_seeds(cfg, &trot(0.5, f, None))?;
        let _ = writeln!(
            md,
            "| {f} | {:.2} | {:.3} | {:.3} | {:.3} |",
            v[6], v[3], v[4], v[0]
        );
        goals.frequencies.push((f, v[6], v[0]));
        csv_row(&mut csv, "frequency", &format!("f={f}"), &v);
    }
    let _ = writeln!(
        md,
        "\n## Footswing-height command (trot, vx 0.5 m/s, 3 Hz, mean over seeds)\n"
    );
    let _ = writeln!(
        md,
        "| footswing cmd [m] | measured swing apex [m] | r_cf | r_cv | survival |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    for &h in &cfg.footswing_heights {
        progress(&format!("footswing {h} m"));
        let v = mean_over_seeds(cfg, &trot(0.5, 3.0, Some(h)))?;
        let _ = writeln!(
            md,
            "| {h} | {:.3} | {:.3} | {:.3} | {:.3} |",
            v[7], v[3], v[4], v[0]
        );
        goals.footswing.push((h, v[7], v[0]));
        csv_row(&mut csv, "footswing", &format!("h={h}"), &v);
    }
    let _ = writeln!(md);
    Ok((md, csv))
}

/// The goals' own runs (issue 12 § 2): each gait on flat ground at vx 0.5 for
/// `acceptance_seconds` and at zero command (drift), and the body-height sweep (trot, vx 0.5).
/// Means over seeds; the rest of the goals' figures come from the other tables' runs.
fn goal_runs(
    policy: Go1Policy<'_>,
    cfg: &EvalConfig,
    goals: &mut GoalMeasurements,
    csv: &mut String,
    progress: &dyn Fn(&str),
) -> Result<(), String> {
    let long = EvalConfig {
        seconds: cfg.acceptance_seconds,
        ..cfg.clone()
    };
    let mean_of = |c: &EvalConfig, patch: CommandPatch| -> Result<Metrics, String> {
        let seeds = c.seeds.max(1);
        let mut sum = Metrics::default();
        for seed in 0..seeds {
            let m = one_run(policy, c, &Terrain::default(), patch, seed)?;
            let k = 1.0 / seeds as f64;
            sum.survival += m.survival * k;
            sum.r_vx += m.r_vx * k;
            sum.r_wz += m.r_wz * k;
            sum.r_cf += m.r_cf * k;
            sum.r_cv += m.r_cv * k;
            sum.mean_vx += m.mean_vx * k;
            sum.mean_vy += m.mean_vy * k;
            sum.mean_yaw_rate += m.mean_yaw_rate * k;
            sum.mean_base_height_m += m.mean_base_height_m * k;
        }
        Ok(sum)
    };
    let gait_patch = |gait: &str, vx: f32, height: f32| -> Result<CommandPatch, String> {
        Ok(CommandPatch {
            gait: Some(
                wtw_core::gait::GaitPreset::from_name(gait)
                    .ok_or_else(|| format!("unknown gait {gait:?}"))?,
            ),
            vx: Some(vx),
            freq: Some(3.0),
            height: Some(height),
            ..CommandPatch::default()
        })
    };
    for gait in &cfg.gaits {
        progress(&format!("goals: {gait}, flat and zero command"));
        let m = mean_of(&long, gait_patch(gait, 0.5, 0.0)?)?;
        goals
            .flat
            .push((gait.clone(), [m.r_vx, m.r_wz, m.r_cf, m.r_cv, m.survival]));
        goal_csv_row(csv, &format!("flat,{gait},0.5,0"), &m);
        // Drift per seed: the largest |mean| counts, so drifts of opposite sign cannot cancel.
        let (mut yaw, mut vx, mut vy, mut survival) = (0.0f64, 0.0f64, 0.0f64, 1.0f64);
        for seed in 0..long.seeds.max(1) {
            let m = one_run(
                policy,
                &long,
                &Terrain::default(),
                gait_patch(gait, 0.0, 0.0)?,
                seed,
            )?;
            for (largest, v) in [
                (&mut yaw, m.mean_yaw_rate),
                (&mut vx, m.mean_vx),
                (&mut vy, m.mean_vy),
            ] {
                if v.abs() > largest.abs() {
                    *largest = v;
                }
            }
            survival = survival.min(m.survival);
            goal_csv_row(csv, &format!("drift seed {seed},{gait},0,0"), &m);
        }
        goals.drift.push((gait.clone(), yaw, vx, vy, survival));
    }
    for &h in &cfg.goal_heights {
        progress(&format!("goals: body height {h}"));
        let m = mean_of(cfg, gait_patch("trot", 0.5, h)?)?;
        goals.heights.push((h, m.mean_base_height_m, m.survival));
        goal_csv_row(csv, &format!("height,trot,0.5,{h}"), &m);
    }
    Ok(())
}

/// Least-squares slope of `y` against `x` (with an intercept); NaN for fewer than two distinct x.
pub fn fitted_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = (
        points.iter().map(|p| p.0).sum::<f64>() / n,
        points.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx > 0.0 {
        sxy / sxx
    } else {
        f64::NAN
    }
}

/// Does the robot turn when told to? Each gait at vx 0.5 m/s, 3 Hz, for every yaw-rate
/// command in `cfg.yaw_commands`: the measured yaw rate (mean over seeds) and its fitted slope
/// against the command (1 = follows it; 0 = ignores it). Not one of issue 12's goals (those take
/// r_wz at a zero yaw command only), which is how the campaign's policies came to walk straight
/// whatever the yaw stick said (docs/training.md, "Turning and the action σ").
fn turning_table(
    policy: Go1Policy<'_>,
    cfg: &EvalConfig,
    progress: &dyn Fn(&str),
) -> Result<(String, String), String> {
    let mut md = String::new();
    let mut csv = String::from("gait,yaw_cmd,mean_yaw_rate,r_wz,mean_vx,survival\n");
    let _ = writeln!(
        md,
        "## Yaw-rate command (vx 0.5 m/s, 3 Hz, mean over seeds)\n"
    );
    let heads: Vec<String> = cfg.yaw_commands.iter().map(|w| format!("ωz {w}")).collect();
    let _ = writeln!(
        md,
        "| gait | {} | slope | worst survival |",
        heads.join(" | ")
    );
    let _ = writeln!(md, "|---|{}---:|---:|", "---:|".repeat(heads.len()));
    let seeds = cfg.seeds.max(1);
    for gait in &cfg.gaits {
        progress(&format!("turning: {gait}"));
        let preset = wtw_core::gait::GaitPreset::from_name(gait)
            .ok_or_else(|| format!("unknown gait {gait:?}"))?;
        let (mut points, mut cells, mut worst) = (Vec::new(), Vec::new(), 1.0f64);
        for &w in &cfg.yaw_commands {
            let patch = CommandPatch {
                gait: Some(preset),
                vx: Some(0.5),
                yaw: Some(w),
                freq: Some(3.0),
                ..CommandPatch::default()
            };
            let (mut yaw, mut r_wz, mut vx, mut survival) = (0.0, 0.0, 0.0, 0.0);
            for seed in 0..seeds {
                let m = one_run(policy, cfg, &Terrain::default(), patch, seed)?;
                let k = 1.0 / seeds as f64;
                yaw += m.mean_yaw_rate * k;
                r_wz += m.r_wz * k;
                vx += m.mean_vx * k;
                survival += m.survival * k;
            }
            worst = worst.min(survival);
            points.push((w as f64, yaw));
            cells.push(format!("{yaw:+.2}"));
            let _ = writeln!(csv, "{gait},{w},{yaw:.5},{r_wz:.5},{vx:.5},{survival:.5}");
        }
        let _ = writeln!(
            md,
            "| {gait} | {} | {:.2} | {worst:.2} |",
            cells.join(" | "),
            fitted_slope(&points)
        );
    }
    let _ = writeln!(md);
    Ok((md, csv))
}

/// One `goals.csv` row: the run's key columns, then its metrics.
fn goal_csv_row(csv: &mut String, key: &str, m: &Metrics) {
    let v = [
        m.survival,
        m.r_vx,
        m.r_wz,
        m.r_cf,
        m.r_cv,
        m.mean_vx,
        m.mean_vy,
        m.mean_yaw_rate,
        m.mean_base_height_m,
    ];
    let values: Vec<String> = v.iter().map(|x| format!("{x:.5}")).collect();
    let _ = writeln!(csv, "{key},{}", values.join(","));
}

fn one_run_with_latency(
    policy: Go1Policy<'_>,
    cfg: &EvalConfig,
    terrain: &Terrain,
    patch: CommandPatch,
    seed: u64,
    delay_s: f64,
    drop: f64,
) -> Result<Metrics, String> {
    let scenario = Scenario {
        name: "eval".into(),
        description: String::new(),
        seconds: cfg.seconds,
        base: patch,
        segments: vec![],
        pushes: vec![],
        terrain: terrain.clone(),
        friction_changes: vec![],
        latency: Default::default(),
        noise: Default::default(),
    };
    let mut rc = RunConfig::new(scenario);
    rc.seed = seed;
    rc.actuator = cfg.actuator;
    rc.action_delay_s = Some(delay_s);
    rc.drop_probability = Some(drop);
    rc.physics = cfg.physics.clone();
    Ok(run(policy, &rc)?.metrics)
}

/// Renders the key scenarios — each evaluated gait's built-in scenario (vx 0.5 m/s, 3 Hz) and,
/// for trot, the 16 cm platforms — to `video_<name>.gif` in `out`; returns a Markdown list.
fn key_videos(
    policy: Go1Policy<'_>,
    cfg: &EvalConfig,
    out: &Path,
    progress: &dyn Fn(&str),
) -> Result<String, String> {
    let mut names: Vec<String> = cfg.gaits.clone();
    if cfg.gaits.iter().any(|g| g == "trot") {
        names.push("platforms".into());
    }
    let mut md = String::from(
        "## Videos

",
    );
    for name in names {
        progress(&format!("video: {name}"));
        let mut rc = RunConfig::new(Scenario::load(&name)?);
        rc.seconds = Some(cfg.video_seconds);
        rc.actuator = cfg.actuator;
        rc.policy_delay_s = Some(cfg.action_delay_s);
        rc.physics = cfg.physics.clone();
        let path = out.join(format!("video_{name}.gif"));
        rc.video = Some(crate::video::VideoConfig::new(&path));
        let r = run(policy, &rc)?;
        let _ = writeln!(
            md,
            "- `{}`: {name}, {} s, survival {:.2}",
            path.file_name().and_then(|f| f.to_str()).unwrap_or(""),
            cfg.video_seconds,
            r.metrics.survival
        );
    }
    md.push('\n');
    Ok(md)
}

/// Runs the sweep and writes `eval.md`, `robustness.csv`, `power.csv`, `heatmap.csv` and
/// `heatmap_r_vx.png` / `heatmap_r_wz.png` into `out`. Returns the Markdown.
pub fn run_eval(
    policy: Go1Policy<'_>,
    policy_note: &str,
    cfg: &EvalConfig,
    out: &Path,
    progress: &dyn Fn(&str),
) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut md = String::new();
    let _ = writeln!(md, "# wtw-sim eval\n\n{policy_note}\n");
    let _ = writeln!(
        md,
        "{} s per run, {} seed(s), actuator {:?}, action delay {:.0} ms (the latency table sweeps it). Metrics as in docs/sim-harness.md (1 = perfect).\n",
        cfg.seconds, cfg.seeds, cfg.actuator, cfg.action_delay_s * 1e3
    );

    if cfg.videos {
        md.push_str(&key_videos(policy, cfg, out, progress)?);
    }
    let mut goals = GoalMeasurements::default();
    let mut csv = String::from(
        "run,gait,vx,height,survival,r_vx,r_wz,r_cf,r_cv,mean_vx,mean_vy,mean_yaw_rate,height_m\n",
    );
    goal_runs(policy, cfg, &mut goals, &mut csv, progress)?;
    write(out, "goals.csv", &csv)?;
    // The goals' table goes first; it is written once every table's runs are in.
    let goals_at = md.len();
    let (behaviour, csv) = behaviour_tables(policy, cfg, &mut goals, progress)?;
    md.push_str(&behaviour);
    write(out, "behaviour.csv", &csv)?;
    let (turning, csv) = turning_table(policy, cfg, progress)?;
    md.push_str(&turning);
    write(out, "yaw.csv", &csv)?;

    // Robustness table.
    let terrains = [
        ("flat", Terrain::default()),
        (
            "platforms 16 cm",
            Terrain {
                friction: 1.0,
                platforms: Some(Platforms {
                    max_height: 0.16,
                    size: 0.5,
                    start_x: 0.6,
                    length: 12.0,
                    width: 4.0,
                }),
            },
        ),
    ];
    let mut csv = String::from("terrain,gait,metric,mean,std\n");
    let _ = writeln!(md, "## Robustness (vx 0.5 m/s, 3 Hz)\n");
    let _ = writeln!(
        md,
        "| terrain | gait | r_vx | r_wz | r_cf | r_cv | survival |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for (tname, terrain) in &terrains {
        for gait in &cfg.gaits {
            progress(&format!("robustness: {tname}, {gait}"));
            let mut per_metric: [Vec<f64>; 5] = Default::default();
            let mut mean_vx = Vec::new();
            for seed in 0..cfg.seeds {
                let patch = CommandPatch {
                    gait: Some(
                        wtw_core::gait::GaitPreset::from_name(gait)
                            .ok_or_else(|| format!("unknown gait {gait:?}"))?,
                    ),
                    vx: Some(0.5),
                    freq: Some(3.0),
                    ..CommandPatch::default()
                };
                let m = one_run(policy, cfg, terrain, patch, seed)?;
                mean_vx.push(m.mean_vx);
                for (k, v) in [m.r_vx, m.r_wz, m.r_cf, m.r_cv, m.survival]
                    .into_iter()
                    .enumerate()
                {
                    per_metric[k].push(v);
                }
            }
            let _ = write!(md, "| {tname} | {gait} |");
            for (k, name) in ["r_vx", "r_wz", "r_cf", "r_cv", "survival"]
                .iter()
                .enumerate()
            {
                let (m, s) = mean_std(&per_metric[k]);
                if *name == "survival" && terrain.platforms.is_some() {
                    goals
                        .platforms
                        .push((gait.clone(), m, mean_std(&mean_vx).0));
                }
                let _ = write!(md, " {m:.3} ± {s:.3} |");
                let _ = writeln!(csv, "{tname},{gait},{name},{m:.6},{s:.6}");
            }
            let _ = writeln!(md);
        }
    }
    write(out, "robustness.csv", &csv)?;

    // Power table: one axis varied at a time about (vx 0.5... , 3 Hz, height 0).
    let mut csv = String::from("gait,vx,freq,height,mean_power_w,survival,mean_vx\n");
    let _ = writeln!(md, "\n## Mechanical power [W] (flat, seed 0)\n");
    let _ = writeln!(
        md,
        "| gait | vx | f [Hz] | height [m] | power [W] | survival | measured vx |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for gait in &cfg.gaits {
        let mut points: Vec<(f32, f32, f32)> = cfg.speeds.iter().map(|&v| (v, 3.0, 0.0)).collect();
        points.extend(cfg.frequencies.iter().map(|&f| (1.0, f, 0.0)));
        points.extend(cfg.heights.iter().map(|&h| (1.0, 3.0, h)));
        let mut seen = Vec::new();
        points.retain(|p| {
            let fresh = !seen.contains(p);
            seen.push(*p);
            fresh
        });
        progress(&format!("power: {gait}"));
        for (vx, f, h) in points {
            let patch = CommandPatch {
                gait: Some(
                    wtw_core::gait::GaitPreset::from_name(gait)
                        .ok_or_else(|| format!("unknown gait {gait:?}"))?,
                ),
                vx: Some(vx),
                freq: Some(f),
                height: Some(h),
                ..CommandPatch::default()
            };
            let m = one_run(policy, cfg, &Terrain::default(), patch, 0)?;
            if f == 3.0 && h == 0.0 {
                goals
                    .power
                    .push((gait.clone(), vx, m.mean_power_w, m.survival));
            }
            let _ = writeln!(
                md,
                "| {gait} | {vx} | {f} | {h} | {:.1} | {:.2} | {:.2} |",
                m.mean_power_w, m.survival, m.mean_vx
            );
            let _ = writeln!(
                csv,
                "{gait},{vx},{f},{h},{:.4},{:.4},{:.4}",
                m.mean_power_w, m.survival, m.mean_vx
            );
        }
    }
    write(out, "power.csv", &csv)?;

    // Latency injection: action delay and dropped ticks against survival and tracking.
    let mut csv = String::from("delay_ms,drop_probability,survival,r_vx,r_wz,r_cf,r_cv\n");
    let _ = writeln!(
        md,
        "\n## Latency injection (trot, vx 0.5 m/s, 3 Hz, flat, mean over seeds)\n"
    );
    let _ = writeln!(
        md,
        "| delay [ms] | dropped ticks | survival | r_vx | r_wz | r_cf | r_cv |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    progress("latency injection");
    for delay_ms in [0.0, 10.0, 20.0, 30.0] {
        for drop in [0.0, 0.1] {
            let mut sums = [0.0; 5];
            for seed in 0..cfg.seeds {
                let patch = CommandPatch {
                    gait: Some(wtw_core::gait::GaitPreset::Trot),
                    vx: Some(0.5),
                    freq: Some(3.0),
                    ..CommandPatch::default()
                };
                let m = one_run_with_latency(
                    policy,
                    cfg,
                    &Terrain::default(),
                    patch,
                    seed,
                    delay_ms / 1000.0,
                    drop,
                )?;
                for (k, v) in [m.survival, m.r_vx, m.r_wz, m.r_cf, m.r_cv]
                    .into_iter()
                    .enumerate()
                {
                    sums[k] += v / cfg.seeds.max(1) as f64;
                }
            }
            let _ = writeln!(
                md,
                "| {delay_ms} | {:.0} % | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
                drop * 100.0,
                sums[0],
                sums[1],
                sums[2],
                sums[3],
                sums[4]
            );
            let _ = writeln!(
                csv,
                "{delay_ms},{drop},{:.5},{:.5},{:.5},{:.5},{:.5}",
                sums[0], sums[1], sums[2], sums[3], sums[4]
            );
        }
    }
    write(out, "latency.csv", &csv)?;

    // Heat maps over (vx, yaw rate), trot at 3 Hz.
    progress("heat map (trot)");
    let mut csv = String::from("vx,yaw,r_vx,r_wz,survival\n");
    let mut r_vx = vec![vec![0.0; cfg.heat_yaw.len()]; cfg.heat_vx.len()];
    let mut r_wz = r_vx.clone();
    for (i, &vx) in cfg.heat_vx.iter().enumerate() {
        for (j, &yaw) in cfg.heat_yaw.iter().enumerate() {
            let patch = CommandPatch {
                gait: Some(wtw_core::gait::GaitPreset::Trot),
                vx: Some(vx),
                yaw: Some(yaw),
                freq: Some(3.0),
                ..CommandPatch::default()
            };
            let m = one_run(policy, cfg, &Terrain::default(), patch, 0)?;
            r_vx[i][j] = m.r_vx;
            r_wz[i][j] = m.r_wz;
            let _ = writeln!(
                csv,
                "{vx},{yaw},{:.5},{:.5},{:.4}",
                m.r_vx, m.r_wz, m.survival
            );
        }
    }
    write(out, "heatmap.csv", &csv)?;
    let xs: Vec<f64> = cfg.heat_vx.iter().map(|&v| v as f64).collect();
    let ys: Vec<f64> = cfg.heat_yaw.iter().map(|&v| v as f64).collect();
    let _ = writeln!(md, "\n## Velocity tracking heat maps (trot, 3 Hz)\n\nheatmap.csv, heatmap_r_vx.png, heatmap_r_wz.png\n");
    let mut plots_ok = true;
    for (name, values) in [("r_vx", &r_vx), ("r_wz", &r_wz)] {
        let path = out.join(format!("heatmap_{name}.png"));
        if let Err(e) = crate::plot::write_heatmap(
            &path,
            &format!("{name} over commands (trot)"),
            "vx command [m/s]",
            "yaw-rate command [rad/s]",
            &xs,
            &ys,
            values,
        ) {
            let _ = writeln!(md, "(heat map PNG not written: {e})");
            plots_ok = false;
            break;
        }
    }
    if plots_ok {
        let _ = writeln!(md, "![r_vx](heatmap_r_vx.png) ![r_wz](heatmap_r_wz.png)");
    }
    let condition = format!(
        "{:?}, {:.0} ms action delay",
        cfg.actuator,
        cfg.action_delay_s * 1e3
    );
    md.insert_str(goals_at, &crate::gait_goals::render(&goals, &condition));
    write(out, "eval.md", &md)?;
    Ok(md)
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), String> {
    let p = dir.join(name);
    std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))
}

#[cfg(test)]
mod tests {
    use super::fitted_slope;

    #[test]
    fn the_fitted_slope_is_that_of_the_line_through_the_points() {
        let line: Vec<(f64, f64)> = [-1.0, -0.5, 0.5, 1.0]
            .iter()
            .map(|&x| (x, 0.8 * x + 0.1))
            .collect();
        assert!((fitted_slope(&line) - 0.8).abs() < 1e-12);
        // A robot that ignores the command: slope 0 whatever its offset.
        assert_eq!(fitted_slope(&[(-1.0, 0.2), (1.0, 0.2)]), 0.0);
        assert!(fitted_slope(&[(0.5, 0.1), (0.5, 0.3)]).is_nan());
    }
}
