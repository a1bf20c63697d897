//! `wtw-sim`: the simulation harness's command line.

use clap::{Args, Parser, Subcommand};

/// println! that does not panic when stdout is closed early (e.g. piped into `head`).
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use wtw_sim::actuator::ActuatorModel;
use wtw_sim::policy::PolicySpec;
use wtw_sim::runner::{RunConfig, RunResult};
use wtw_sim::scenario::{CommandPatch, Scenario};

#[derive(Parser)]
#[command(
    name = "wtw-sim",
    about = "Walk These Ways: simulation, evaluation and numerics checks"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

/// Every subcommand takes negative numbers as values (`--vx -0.5`), not as flags.
#[derive(Subcommand)]
#[command(allow_negative_numbers = true)]
// Parsed once per process: the size of the largest variant costs nothing.
#[allow(clippy::large_enum_variant)]
enum Cmd {
    /// Run the adaptation module and body on given histories; one JSON line per case.
    Infer {
        /// Adaptation module: .safetensors, upstream .jit, or a WTWB blob.
        #[arg(long)]
        adaptation: PathBuf,
        /// Body: .safetensors, upstream .jit, or a WTWB blob.
        #[arg(long)]
        body: PathBuf,
        /// JSON file {"cases":[{"name":..,"obs_history":[2100 floats]}]} ("-" for stdin).
        #[arg(long)]
        input: PathBuf,
    },
    /// Run one scenario closed loop: the core controller drives the MuJoCo Go1.
    Run(RunArgs),
    /// The paper's evaluation sweep (robustness, power, velocity heat maps) for one policy.
    Eval(EvalArgs),
    /// Train a gait-conditioned policy with PPO (docs/training.md); writes log.csv, curves.png,
    /// policy.wtwb and a resumable checkpoint into --out.
    Train {
        /// Training settings (JSON; see sim-harness/configs/).
        #[arg(long)]
        config: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Continue from the checkpoint in --out.
        #[arg(long)]
        resume: bool,
        /// Skip the evaluation of the exported policy at the end (into --out/eval).
        #[arg(long)]
        no_eval: bool,
        /// Start from the parameters of the run in this folder (its checkpoint; same network
        /// settings), with a fresh optimiser, curricula and counters: the next stage of a
        /// campaign whose command ranges changed.
        #[arg(long)]
        init_from: Option<PathBuf>,
    },
    /// Draw curves.png from a training log.csv (also while a training runs).
    Curves {
        #[arg(long)]
        log: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// List the built-in scenarios.
    Scenarios,
    /// The simulated Go1 as the robot bridge (lcm_position) over real LCM: publishes the
    /// bridge's state at 500 Hz in real time, applies pd_plustau_targets as the bridge does,
    /// plays a scripted remote; `wtw-go1 run` (or the Python deploy) flies it.
    Bridge(BridgeArgs),
    /// List the built-in RC scripts of `bridge --rc`.
    RcScripts,
    /// Raw MuJoCo throughput of the Go1 model (no controller, no policy): the trainer's
    /// physics-only ceiling on this machine, for the full and the training model.
    PhysicsCeiling {
        /// full | training (default: both, back to back).
        #[arg(long)]
        physics: Option<String>,
        /// <option> attributes replacing the full model's cone and impratio (exploring solver
        /// settings), e.g. 'cone="elliptic" impratio="100" tolerance="1e-6"'.
        #[arg(long)]
        option: Option<String>,
        /// Robots stepped in parallel.
        #[arg(long, default_value_t = 64)]
        envs: usize,
        /// Simulated seconds per robot.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// One JSON line per measurement instead of the table.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct BridgeArgs {
    /// Built-in RC script (see `wtw-sim rc-scripts`) or an RC script JSON file.
    #[arg(long, default_value = "walk")]
    rc: String,
    /// Length [s] (default: the script's).
    #[arg(long)]
    seconds: Option<f64>,
    /// LCM URL [default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=255].
    #[arg(long)]
    url: Option<String>,
    /// Damp after this long without a command (a safer bridge). Default: none, as the stock
    /// bridge, which holds the last command forever.
    #[arg(long)]
    watchdog_ms: Option<f64>,
    /// Physics rate [Hz] (a multiple of the bridge's 500 Hz; of 1000 Hz with `--actuator net`).
    #[arg(long, default_value_t = 1000.0)]
    physics_hz: f64,
    /// PowerProtect-like level 1-10 (the WTW bridge: 9; 10 = off).
    #[arg(long, default_value_t = 9)]
    power_level: u8,
    /// The drives: `pd` (the command's PD law) or `net` (the WTW actuator network, fitted to a
    /// real Go1; what the campaign policies trained on).
    #[arg(long, default_value = "pd")]
    actuator: String,
    /// State (bridge → runner) latency, jitter [ms], loss, duplicate, reorder probabilities.
    #[arg(long, default_value_t = 0.0)]
    state_latency_ms: f64,
    #[arg(long, default_value_t = 0.0)]
    state_jitter_ms: f64,
    #[arg(long, default_value_t = 0.0)]
    state_loss: f64,
    #[arg(long, default_value_t = 0.0)]
    state_duplicate: f64,
    #[arg(long, default_value_t = 0.0)]
    state_reorder: f64,
    /// Command (runner → bridge) latency, jitter [ms] and loss.
    #[arg(long, default_value_t = 0.0)]
    cmd_latency_ms: f64,
    #[arg(long, default_value_t = 0.0)]
    cmd_jitter_ms: f64,
    #[arg(long, default_value_t = 0.0)]
    cmd_loss: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print the summary as one JSON line on stdout (and nothing else there).
    #[arg(long)]
    json: bool,
    /// Also write the summary JSON to this file.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// Write contacts.png, velocity.png and torques.png into this folder.
    #[arg(long)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct PolicyArgs {
    /// `default` (the project's trained four-gait policy, embedded), `zero` (every action 0: the
    /// default pose under PD; stands, does not walk), or a weights file (blob/safetensors/.jit):
    /// a WTW body, or a whole policy with adaptation.* and body.* (WTW or the small trained shape).
    #[arg(long, default_value = "default")]
    policy: String,
    /// Adaptation module for a body-only --policy file.
    #[arg(long)]
    adaptation: Option<PathBuf>,
    /// Actuator model: pd (the drivers' PD law) or net (the WTW actuator network). Default: the
    /// one the policy file says it was trained with, else pd.
    #[arg(long)]
    actuator: Option<String>,
    /// Physics model: full (evaluation's) or training (the trainer's cheaper solver settings;
    /// for measuring the gap between the two).
    #[arg(long, default_value = "full")]
    physics: String,
    /// Run the policy mirror-equivariant: the mean of its action and the mirror of its action
    /// at the mirrored history (two inferences per tick; removes any left/right preference).
    /// Default: as the policy file says (`meta.inference`), else as trained.
    #[arg(long, conflicts_with = "as_trained")]
    symmetrize: bool,
    /// Run the network's own answer even if the policy file says to symmetrize it.
    #[arg(long)]
    as_trained: bool,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct RunArgs {
    /// go1 (the WTW controller from wtw-core), go2 (Unitree's legged_gym policy, the outside
    /// check of the harness), or a robot JSON file (see sim-harness/robots/go2.json).
    #[arg(long, default_value = "go1")]
    robot: String,
    /// legged_gym robots: frame of the base-velocity observation. world = the reference
    /// deploy_go2.py (straight-line anchors); body = as trained (use for turning).
    #[arg(long, default_value = "world")]
    linvel_frame: String,
    /// legged_gym robots: the command starts at this time [s] (0 before).
    #[arg(long, default_value_t = 0.0)]
    command_from: f64,
    #[command(flatten)]
    policy: PolicyArgs,
    /// Built-in scenario name (see `wtw-sim scenarios`) or a scenario JSON file.
    #[arg(long, default_value = "stand")]
    scenario: String,
    /// Length [s] (default: the scenario's).
    #[arg(long)]
    seconds: Option<f64>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print the result as one JSON object on the last line of stdout.
    #[arg(long)]
    json: bool,
    /// Write contacts.png, velocity.png and torques.png into this folder.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write every control tick to this CSV file: commanded and measured velocity, base
    /// height, gait index, per foot the sole height, the footswing target, the desired and the
    /// measured contact, and per joint the angle, the target and the torque.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Render the run to an animated GIF (offscreen over EGL, camera following the trunk,
    /// caption: time, gait, commanded / measured velocity, feet contacts).
    #[arg(long)]
    video: Option<PathBuf>,
    /// Playback speed of --video (1 = real time).
    #[arg(long, default_value_t = 1.0)]
    video_speed: f64,
    /// Frames per simulated second of --video.
    #[arg(long, default_value_t = 25.0)]
    video_fps: f64,
    /// Show the run in MuJoCo's interactive viewer at real time (needs a display; closing the
    /// window ends the run).
    #[arg(long)]
    viewer: bool,
    /// Frame size of --video, WIDTHxHEIGHT.
    #[arg(long, default_value = "320x240")]
    video_size: String,
    /// Action delay [ms] (overrides the scenario).
    #[arg(long)]
    action_delay_ms: Option<f64>,
    /// Probability a tick's targets are dropped (overrides the scenario).
    #[arg(long)]
    drop_prob: Option<f64>,
    #[arg(long)]
    vx: Option<f32>,
    #[arg(long)]
    vy: Option<f32>,
    #[arg(long)]
    yaw: Option<f32>,
    /// trot | pronk | bound | pace
    #[arg(long)]
    gait: Option<String>,
    #[arg(long)]
    freq: Option<f32>,
    #[arg(long)]
    footswing: Option<f32>,
    /// Body height offset from 0.30 m [m].
    #[arg(long)]
    height: Option<f32>,
    #[arg(long)]
    pitch: Option<f32>,
    #[arg(long)]
    stance_width: Option<f32>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct EvalArgs {
    #[command(flatten)]
    policy: PolicyArgs,
    /// Output folder for eval.md, *.csv and heat-map PNGs.
    #[arg(long, default_value = "out/eval")]
    out: PathBuf,
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Length of each run [s].
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Also render the key scenarios (one clip per gait, the platforms) to video_*.gif.
    #[arg(long)]
    video: bool,
    /// Action delay of every run but the latency sweep [ms]. Default: the delay the policy file
    /// says it was trained with, else 0.
    #[arg(long)]
    action_delay_ms: Option<f64>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Infer {
            adaptation,
            body,
            input,
        } => infer(&adaptation, &body, &input),
        Cmd::Run(args) => run(&args),
        Cmd::Eval(args) => eval(&args),
        Cmd::Train {
            config,
            out,
            resume,
            no_eval,
            init_from,
        } => train(&config, &out, resume, init_from.as_deref(), !no_eval),
        Cmd::Curves { log, out } => wtw_sim::plot::write_training_curves(&log, &out)
            .map(|()| outln!("written {}", out.display())),
        Cmd::Bridge(args) => bridge(&args),
        Cmd::RcScripts => {
            for name in wtw_sim::bridge::rc_script::builtin_names() {
                let d = wtw_sim::bridge::rc_script::RcScript::load(name)
                    .map(|s| s.description)
                    .unwrap_or_default();
                outln!("{name:14} {d}");
            }
            Ok(())
        }
        Cmd::PhysicsCeiling {
            physics,
            option,
            envs,
            seconds,
            threads,
            json,
        } => physics_ceiling(physics.as_deref(), option, envs, seconds, threads, json),
        Cmd::Scenarios => {
            for (name, text) in wtw_sim::scenario::BUILTIN {
                let d = Scenario::from_json(text)
                    .map(|s| s.description)
                    .unwrap_or_default();
                outln!("{name:10} {d}");
            }
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wtw-sim: {e}");
            ExitCode::FAILURE
        }
    }
}

fn physics_ceiling(
    physics: Option<&str>,
    option: Option<String>,
    envs: usize,
    seconds: f64,
    threads: usize,
    json: bool,
) -> Result<(), String> {
    use wtw_sim::model::PhysicsModel;
    if threads > 0 {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global();
    }
    let models = match (physics, option) {
        (_, Some(option)) => vec![PhysicsModel::Custom { option }],
        (Some(p), None) => vec![PhysicsModel::parse(p)?],
        (None, None) => vec![PhysicsModel::Full, PhysicsModel::Training],
    };
    let mut rows = Vec::new();
    for m in &models {
        rows.push(wtw_sim::physics_ceiling::measure(m, envs, seconds)?);
    }
    if json {
        for r in &rows {
            outln!("{}", serde_json::to_string(r).map_err(|e| e.to_string())?);
        }
        return Ok(());
    }
    outln!("| physics | threads | envs | physics steps/s | env-steps/s ceiling | contacts/step | final height [m] |");
    outln!("|---|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        outln!(
            "| {} | {} | {} | {:.0} | {:.0} | {:.1} | {:.3} |",
            r.physics,
            r.threads,
            r.envs,
            r.physics_steps_per_s,
            r.env_steps_per_s,
            r.mean_contacts,
            r.final_height
        );
    }
    if let [full, training] = rows.as_slice() {
        outln!(
            "training / full: {:.2}×",
            training.physics_steps_per_s / full.physics_steps_per_s
        );
    }
    Ok(())
}

fn train(
    config: &Path,
    out: &Path,
    resume: bool,
    init_from: Option<&Path>,
    evaluate: bool,
) -> Result<(), String> {
    let s = wtw_sim::train::train(config, out, resume, init_from, true)?;
    outln!("| iterations | env steps | wall [s] | env steps/s | optimiser samples/s | rollout share | episode [s] | time-outs |");
    outln!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    outln!(
        "| {} | {} | {:.0} | {:.0} | {:.0} | {:.2} | {:.1} | {:.2} |",
        s.iterations,
        s.env_steps,
        s.wall_s,
        s.env_steps_per_s,
        s.optimizer_samples_per_s,
        s.rollout_fraction,
        s.mean_episode_s,
        s.timeout_fraction
    );
    outln!("written to {}", out.display());
    if !evaluate {
        return Ok(());
    }
    // A quick look with the harness metrics (trot only, one seed; `wtw-sim eval` for the full
    // sweep), at the condition the export says it trained under.
    let policy = out.join("policy.wtwb");
    let spec = match PolicySpec::parse(&policy.to_string_lossy(), None) {
        Ok(s) => s,
        Err(e) => {
            outln!("no evaluation: {e}");
            return Ok(());
        }
    };
    let cfg = wtw_sim::eval::EvalConfig {
        seeds: 1,
        seconds: 5.0,
        acceptance_seconds: 10.0,
        gaits: vec!["trot".into()],
        videos: true,
        video_seconds: 4.0,
        ..wtw_sim::eval::EvalConfig::at(spec.trained())
    };
    let note = format!(
        "policy `{}` (quick evaluation at the end of training)",
        policy.display()
    );
    let md = wtw_sim::eval::run_eval(spec.policy()?, &note, &cfg, &out.join("eval"), &|s| {
        eprintln!("eval: {s}")
    })?;
    outln!("{md}");
    Ok(())
}

fn infer(adaptation: &Path, body: &Path, input: &Path) -> Result<(), String> {
    let a = wtw_sim::infer::load_module(adaptation)?;
    let b = wtw_sim::infer::load_module(body)?;
    let text = if input.as_os_str() == "-" {
        std::io::read_to_string(std::io::stdin()).map_err(|e| format!("stdin: {e}"))?
    } else {
        std::fs::read_to_string(input).map_err(|e| format!("{}: {e}", input.display()))?
    };
    for line in wtw_sim::infer::run(&a, &b, &text)? {
        outln!("{line}");
    }
    Ok(())
}

/// The policy and the actuator to simulate it with: `--actuator` if given, else the one the
/// policy file says it was trained with, else PD.
fn load_policy(args: &PolicyArgs) -> Result<(PolicySpec, ActuatorModel), String> {
    let spec = PolicySpec::parse(&args.policy, args.adaptation.as_deref())?.symmetrized(
        wtw_core::symmetry::Inference::forced(args.symmetrize, args.as_trained),
    );
    let actuator = match &args.actuator {
        Some(a) => ActuatorModel::parse(a)?,
        None => spec.trained().map_or(ActuatorModel::Pd, |t| t.actuator),
    };
    Ok((spec, actuator))
}

fn bridge(args: &BridgeArgs) -> Result<(), String> {
    use wtw_sim::bridge::link::LinkFaults;
    use wtw_sim::bridge::{rc_script::RcScript, run_bridge, BridgeConfig};
    let url = match &args.url {
        Some(u) => wtw_lcm::url::UdpmUrl::parse(u),
        None => wtw_lcm::url::UdpmUrl::from_env_or_default(),
    }
    .map_err(|e| format!("--url: {e}"))?;
    if !(args.physics_hz.is_finite() && args.physics_hz >= 500.0) {
        return Err("--physics-hz must be at least the bridge's 500 Hz".into());
    }
    let mut cfg = BridgeConfig::new(url, RcScript::load(&args.rc)?);
    cfg.seconds = args.seconds;
    cfg.physics_dt = 1.0 / args.physics_hz;
    cfg.watchdog_ms = args.watchdog_ms;
    cfg.power_level = args.power_level;
    cfg.actuator = wtw_sim::actuator::ActuatorModel::parse(&args.actuator)?;
    cfg.seed = args.seed;
    cfg.record_trace = args.plot.is_some();
    cfg.progress = !args.json && std::io::IsTerminal::is_terminal(&std::io::stderr());
    cfg.state_link = LinkFaults {
        latency_ms: args.state_latency_ms,
        jitter_ms: args.state_jitter_ms,
        loss: args.state_loss,
        duplicate: args.state_duplicate,
        reorder: args.state_reorder,
        reorder_ms: 5.0,
    };
    cfg.command_link = LinkFaults {
        latency_ms: args.cmd_latency_ms,
        jitter_ms: args.cmd_jitter_ms,
        loss: args.cmd_loss,
        reorder_ms: 5.0,
        ..LinkFaults::default()
    };
    cfg.validate()?;
    let hint = wtw_sim::policy::PolicySpec::parse("default", None)?
        .trained()
        .map(|t| {
            let (actuator, latency_ms) = wtw_sim::bridge::drives_for(&t);
            format!(
                " (its training condition: --actuator {} --cmd-latency-ms {latency_ms})",
                actuator.name()
            )
        })
        .unwrap_or_default();
    eprintln!(
        "wtw-sim bridge: virtual Go1 on {url}, RC script {:?} ({} s), drives {}, command latency {} ms; start `wtw-go1 run --policy default` beside it{hint}",
        args.rc,
        cfg.seconds.unwrap_or(cfg.script.seconds),
        cfg.actuator.name(),
        args.cmd_latency_ms
    );
    let (summary, trace) = run_bridge(&cfg)?;
    let json = serde_json::to_string(&summary).map_err(|e| e.to_string())?;
    if let Some(p) = &args.summary {
        std::fs::write(p, format!("{json}\n")).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    if args.json {
        outln!("{json}");
    } else {
        print_bridge_table(&summary);
    }
    if let Some(dir) = &args.plot {
        match wtw_sim::plot::write_run_plots(
            dir,
            &format!("virtual bridge, RC script {}", args.rc),
            &trace,
        ) {
            Ok(files) => eprintln!("plots: {}", files.join(", ")),
            Err(e) => eprintln!("wtw-sim: {e}"),
        }
    }
    Ok(())
}

fn print_bridge_table(s: &wtw_sim::bridge::BridgeSummary) {
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
    outln!("| survival | fell at [s] | commands | rate [Hz] | max gap [ms] | latency p50 / p99 [µs] | watchdog trip [s] | late ticks |");
    outln!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    outln!(
        "| {:.3} | {} | {} | {:.1} | {:.1} | {:.0} / {:.0} | {} | {} |",
        s.survival,
        opt(s.fell_at),
        s.commands_received,
        s.command_rate_hz,
        s.max_command_gap_ms,
        s.latency_us_p50,
        s.latency_us_p99,
        opt(s.watchdog_tripped_at),
        s.late_ticks
    );
    outln!();
    outln!("| phase | t0–t1 [s] | vx [m/s] | vy [m/s] | yaw rate [rad/s] | height [m] | gait | steps/s | damping | pose / target error end [rad] |");
    outln!("|---|---|---:|---:|---:|---:|---|---:|---:|---:|");
    for p in &s.phases {
        outln!(
            "| {} | {:.1}–{:.1} | {:+.3} | {:+.3} | {:+.3} | {:.3} | {} | {:.2} | {:.2} | {:.3} / {:.3} |",
            p.name, p.t0, p.t1, p.mean_vx, p.mean_vy, p.mean_yaw_rate, p.mean_height, p.gait, p.step_hz,
            p.damping_fraction, p.pose_error_end, p.target_error_end
        );
    }
}

fn run(args: &RunArgs) -> Result<(), String> {
    if args.robot != "go1" {
        return run_legged_gym(args);
    }
    let (spec, actuator) = load_policy(&args.policy)?;
    let scenario = Scenario::load(&args.scenario)?;
    let mut cfg = RunConfig::new(scenario);
    cfg.seconds = args.seconds;
    cfg.seed = args.seed;
    cfg.actuator = actuator;
    cfg.physics = wtw_sim::model::PhysicsModel::parse(&args.policy.physics)?;
    // The flag, else the scenario's latency, else the policy's training delay (the runner's order).
    cfg.action_delay_s = args.action_delay_ms.map(|ms| ms / 1000.0);
    cfg.policy_delay_s = spec.trained().map(|t| t.action_delay_s);
    cfg.drop_probability = args.drop_prob;
    cfg.record_trace = args.plot.is_some() || args.trace.is_some();
    cfg.progress = true;
    cfg.viewer = args.viewer;
    cfg.video = match &args.video {
        Some(p) => {
            let mut v = wtw_sim::video::VideoConfig::new(p);
            v.speed = args.video_speed;
            v.fps = args.video_fps;
            let (w, h) = args
                .video_size
                .split_once('x')
                .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                .ok_or_else(|| {
                    format!("--video-size {:?}: expected WIDTHxHEIGHT", args.video_size)
                })?;
            (v.width, v.height) = (w, h);
            Some(v)
        }
        None => None,
    };
    cfg.overrides = CommandPatch {
        gait: args
            .gait
            .as_deref()
            .map(|g| {
                wtw_core::gait::GaitPreset::from_name(g)
                    .ok_or_else(|| format!("--gait {g:?}: expected trot, pronk, bound or pace"))
            })
            .transpose()?,
        vx: args.vx,
        vy: args.vy,
        yaw: args.yaw,
        height: args.height,
        freq: args.freq,
        footswing: args.footswing,
        pitch: args.pitch,
        stance_width: args.stance_width,
        ..CommandPatch::default()
    };
    let result = wtw_sim::runner::run(spec.policy()?, &cfg)?;
    print_table(&spec, &result, actuator);
    if args.viewer {
        outln!("viewer: {} frames shown", result.viewer_frames);
    }
    if let Some(v) = &result.video {
        let simulated = v.frames as f64 / args.video_fps;
        outln!(
            "video: {} ({} frames, rendering {:.1} s = {:.2} s per simulated second)",
            v.path.display(),
            v.frames,
            v.render_s,
            v.render_s / simulated.max(1e-9)
        );
    }
    if let Some(dir) = &args.plot {
        let title = format!(
            "{} ({}, seed {})",
            result.scenario,
            spec.label(),
            result.seed
        );
        match wtw_sim::plot::write_run_plots(dir, &title, &result.trace) {
            Ok(files) => outln!("plots: {}", files.join(", ")),
            Err(e) => eprintln!("wtw-sim: {e}"),
        }
    }
    if let Some(path) = &args.trace {
        std::fs::write(path, wtw_sim::runner::trace_csv(&result.trace))
            .map_err(|e| format!("--trace {}: {e}", path.display()))?;
        outln!("trace: {} ({} ticks)", path.display(), result.trace.len());
    }
    if args.json {
        outln!("{}", result_json(&spec, &result, actuator));
    }
    Ok(())
}

fn print_table(spec: &PolicySpec, r: &RunResult, actuator: ActuatorModel) {
    let m = &r.metrics;
    let t = &r.timing;
    outln!("{}", spec.disclaimer());
    outln!(
        "scenario {} | {:.1} s | seed {} | policy {} | actuator {:?} | action delay {:.0} ms",
        r.scenario,
        r.seconds,
        r.seed,
        spec.label(),
        actuator,
        r.action_delay_s * 1e3
    );
    if let Some(t) = spec.trained() {
        let same = t.actuator == actuator && (t.action_delay_s - r.action_delay_s).abs() < 1e-9;
        outln!(
            "trained under: actuator {:?}, action delay {:.0} ms{}",
            t.actuator,
            t.action_delay_s * 1e3,
            if same {
                " (this run)"
            } else {
                " (not this run)"
            }
        );
    }
    outln!("+----------------------+------------+");
    let row = |k: &str, v: String| outln!("| {k:<20} | {v:>10} |");
    row("survival", format!("{:.3}", m.survival));
    row("r_vx", format!("{:.3}", m.r_vx));
    row("r_wz", format!("{:.3}", m.r_wz));
    row("r_cf", format!("{:.3}", m.r_cf));
    row("r_cv", format!("{:.3}", m.r_cv));
    row("mean power [W]", format!("{:.1}", m.mean_power_w));
    row(
        "mean base height [m]",
        format!("{:.4}", m.mean_base_height_m),
    );
    row("mean vx [m/s]", format!("{:.3}", m.mean_vx));
    row("mean yaw rate [r/s]", format!("{:.3}", m.mean_yaw_rate));
    row("controller p50 [µs]", format!("{:.1}", t.controller_us.p50));
    row("controller p99 [µs]", format!("{:.1}", t.controller_us.p99));
    row("controller max [µs]", format!("{:.1}", t.controller_us.max));
    row("tick p99 [µs]", format!("{:.1}", t.tick_us.p99));
    row("physics p50 [µs]", format!("{:.1}", t.physics_us.p50));
    row("deadline misses", format!("{}", t.deadline_misses));
    row("dropped ticks", format!("{}", t.dropped_ticks));
    row("clamped-cmd ticks", format!("{}", r.clamped_ticks));
    if let Some(e) = r.velocity_estimate_rms_m_s {
        row("v estimate rms [m/s]", format!("{e:.3}"));
    }
    outln!("+----------------------+------------+");
    if let Some(at) = r.fell_at {
        outln!(
            "fell at {at:.2} s{}",
            r.fault
                .as_deref()
                .map(|f| format!(" (controller fault {f})"))
                .unwrap_or_default()
        );
    }
}

fn result_json(spec: &PolicySpec, r: &RunResult, actuator: ActuatorModel) -> serde_json::Value {
    let m = &r.metrics;
    let t = &r.timing;
    serde_json::json!({
        "robot": "go1",
        "scenario": r.scenario,
        "policy": spec.label(),
        "actuator": format!("{actuator:?}").to_lowercase(),
        "action_delay_s": r.action_delay_s,
        "seconds": r.seconds,
        "seed": r.seed,
        "survival": m.survival,
        "r_vx": m.r_vx,
        "r_wz": m.r_wz,
        "r_cf": m.r_cf,
        "r_cv": m.r_cv,
        "mean_power_w": m.mean_power_w,
        "mean_base_height_m": m.mean_base_height_m,
        "mean_vx": m.mean_vx,
        "mean_vy": m.mean_vy,
        "mean_yaw_rate": m.mean_yaw_rate,
        "step_frequency_hz": m.step_frequency_hz,
        "swing_apex_m": m.swing_apex_m,
        "controller_us_p50": t.controller_us.p50,
        "controller_us_p99": t.controller_us.p99,
        "controller_us_max": t.controller_us.max,
        "tick_us_p99": t.tick_us.p99,
        "physics_us_p50": t.physics_us.p50,
        "deadline_misses": t.deadline_misses,
        "dropped_ticks": t.dropped_ticks,
        "clamped_ticks": r.clamped_ticks,
        "velocity_estimate_rms_m_s": r.velocity_estimate_rms_m_s,
        "mean_velocity_estimate": r.mean_velocity_estimate,
        "fell_at": r.fell_at,
        "fault": r.fault,
    })
}

fn eval(args: &EvalArgs) -> Result<(), String> {
    let (spec, actuator) = load_policy(&args.policy)?;
    let at_training = wtw_sim::eval::EvalConfig::at(spec.trained());
    let action_delay_s = args
        .action_delay_ms
        .map_or(at_training.action_delay_s, |ms| ms / 1000.0);
    if !(action_delay_s.is_finite() && (0.0..=0.1).contains(&action_delay_s)) {
        return Err(format!(
            "--action-delay-ms {}: must be in [0, 100]",
            action_delay_s * 1e3
        ));
    }
    let cfg = wtw_sim::eval::EvalConfig {
        seeds: args.seeds,
        seconds: args.seconds,
        actuator,
        action_delay_s,
        videos: args.video,
        physics: wtw_sim::model::PhysicsModel::parse(&args.policy.physics)?,
        ..at_training
    };
    let note = format!("policy `{}` — {}", spec.label(), spec.disclaimer());
    let md = wtw_sim::eval::run_eval(spec.policy()?, &note, &cfg, Path::new(&args.out), &|s| {
        eprintln!("eval: {s}")
    })?;
    outln!("{md}");
    outln!("written to {}", args.out.display());
    Ok(())
}

/// `--robot go2` (or a robot file): the legged_gym closed loop with the reference's settings.
fn run_legged_gym(args: &RunArgs) -> Result<(), String> {
    if args.scenario != "walk" && args.scenario != "stand" {
        return Err(format!(
            "robot {}: scenarios are walk (constant --vx/--vy/--yaw) and stand",
            args.robot
        ));
    }
    let go1_policy_given = !matches!(args.policy.policy.as_str(), "default" | "zero");
    if go1_policy_given || args.plot.is_some() || args.trace.is_some() {
        return Err(
            "--policy, --plot and --trace apply to go1; a robot file names its own policy".into(),
        );
    }
    let robot = wtw_sim::legged_gym::LeggedGymRobot::load(&args.robot)?;
    let frame = wtw_sim::legged_gym::LinVelFrame::parse(&args.linvel_frame)?;
    let command = if args.scenario == "stand" {
        [0.0; 3]
    } else {
        [
            args.vx.unwrap_or(0.5),
            args.vy.unwrap_or(0.0),
            args.yaw.unwrap_or(0.0),
        ]
    };
    let seconds = args.seconds.unwrap_or(20.0);
    let r = robot.run_walk(command, seconds, frame, args.command_from, 2.0)?;
    outln!("{}", robot.file.description);
    outln!(
        "robot {} | cmd ({}, {}, {}) | {seconds} s | lin-vel obs {:?} | means over t in [2, {seconds}] s",
        r.robot, command[0], command[1], command[2], frame
    );
    outln!("+----------------------+------------+");
    let row = |k: &str, v: String| outln!("| {k:<20} | {v:>10} |");
    row("walks", format!("{}", r.walks));
    row("mean vx [m/s]", format!("{:.3}", r.mean_vx));
    row("mean vy [m/s]", format!("{:.3}", r.mean_vy));
    row("mean yaw rate [r/s]", format!("{:.3}", r.mean_yaw_rate));
    row("mean base z [m]", format!("{:.4}", r.mean_base_height_m));
    row(
        "min z, t < 2 s [m]",
        format!("{:.3}", r.min_z_before_window),
    );
    row("min z, t >= 2 s [m]", format!("{:.3}", r.min_z_in_window));
    row("distance x [m]", format!("{:.2}", r.distance_x));
    row("policy p50 [µs]", format!("{:.1}", r.policy_us_p50));
    row("policy p99 [µs]", format!("{:.1}", r.policy_us_p99));
    outln!("+----------------------+------------+");
    if args.json {
        let v = serde_json::to_value(&r).map_err(|e| e.to_string())?;
        outln!("{v}");
    }
    Ok(())
}
