//! One closed-loop run: scenario → commands, `wtw_core::Controller` ↔ simulated Go1 through the
//! [`SensorSource`]/[`TargetSink`] pair, metrics, timing, and (optionally) a trace for plots.

use crate::actuator::ActuatorModel;
use crate::metrics::{Metrics, MetricsAccumulator, Percentiles, TickSample};
use crate::model::{DECIMATION, PHYSICS_DT};
use crate::rng::SplitMix64;
use crate::scenario::{CommandPatch, Scenario};
use crate::sim::{rpy_from_quat, RobotSim, SensorSource, SimOptions, TargetSink};
use serde::Serialize;
use std::time::Instant;
use wtw_core::observation::clamp_command;
use wtw_core::policy::Policy;
use wtw_core::types::{Command, NUM_FEET, NUM_JOINTS};
use wtw_core::{Controller, ControllerOptions, GO1_WTW};

/// Control period [s] (50 Hz).
pub const CONTROL_DT: f64 = PHYSICS_DT * DECIMATION as f64;
/// The real-time deadline of one tick [µs].
pub const DEADLINE_US: f64 = CONTROL_DT * 1e6;
/// A foot counts as in contact above this force [N] (the training code's 1 N test).
pub const CONTACT_FORCE_N: f64 = 1.0;
/// Roll or pitch beyond this [rad] is a fall (as the controller's tilt trip).
pub const FALL_TILT: f64 = 1.0;

/// Everything a run needs besides the policy.
#[derive(Clone, Debug)]
pub struct RunConfig {
    pub scenario: Scenario,
    /// Length [s]; `None` = the scenario's.
    pub seconds: Option<f64>,
    pub seed: u64,
    /// Applied on top of the scenario's command at every tick (CLI overrides).
    pub overrides: CommandPatch,
    pub actuator: ActuatorModel,
    /// Overrides the scenario's latency settings when set.
    pub action_delay_s: Option<f64>,
    /// The delay the policy was trained with ([`crate::policy::TrainingCondition`]): applies
    /// when neither `action_delay_s` nor the scenario's latency sets one.
    pub policy_delay_s: Option<f64>,
    pub drop_probability: Option<f64>,
    pub record_trace: bool,
    pub progress: bool,
    pub controller: ControllerOptions,
    /// Render the run to a GIF (offscreen, camera following the trunk).
    pub video: Option<crate::video::VideoConfig>,
    /// Show the run in MuJoCo's interactive viewer, paced at real time (needs a display);
    /// closing the window ends the run.
    pub viewer: bool,
    /// The physics model (evaluation: the full one).
    pub physics: crate::model::PhysicsModel,
}

impl RunConfig {
    pub fn new(scenario: Scenario) -> Self {
        RunConfig {
            scenario,
            seconds: None,
            seed: 0,
            overrides: CommandPatch::default(),
            actuator: ActuatorModel::Pd,
            action_delay_s: None,
            policy_delay_s: None,
            drop_probability: None,
            record_trace: false,
            progress: false,
            controller: ControllerOptions::default(),
            video: None,
            viewer: false,
            physics: crate::model::PhysicsModel::Full,
        }
    }

    /// Simulates `trained`'s actuator model and action delay, the delay taking precedence over
    /// the scenario's latency (tests and measurements that hold a policy to its training
    /// condition; `wtw-sim run` instead lets a scenario's latency override it).
    pub fn at_training_condition(mut self, trained: crate::policy::TrainingCondition) -> Self {
        self.actuator = trained.actuator;
        self.action_delay_s = Some(trained.action_delay_s);
        self
    }
}

/// Per-tick record for plots and determinism checks. Foot and joint arrays in SDK order.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TraceTick {
    pub t: f64,
    pub cmd: [f32; 15],
    pub vx: f64,
    pub vy: f64,
    pub wz: f64,
    pub base_pos: [f64; 3],
    pub desired_contact: [f64; 4],
    pub measured_contact: [bool; 4],
    pub torque: [f64; NUM_JOINTS],
    pub q: [f64; NUM_JOINTS],
    pub q_des: [f32; NUM_JOINTS],
    /// The gait index g the controller's last tick ran at (the one `desired_contact` is from).
    pub gait_index: f64,
    /// Foot sole height above z = 0, SDK order [m].
    pub foot_height: [f64; NUM_FEET],
}

impl TraceTick {
    /// The footswing reward's target sole height per foot, SDK order [m]
    /// (`wtw_core::gait::footswing_targets`, the function the training reward uses).
    pub fn footswing_target(&self) -> [f64; NUM_FEET] {
        let c = Command::from_array(self.cmd);
        sdk_feet(wtw_core::gait::footswing_targets(&c, self.gait_index))
    }
}

/// The trace as CSV, one row per control tick (`wtw-sim run --trace`): time, commanded and
/// measured velocity, base height, gait index, per foot (SDK order FR, FL, RR, RL) the sole
/// height, the footswing target, the desired and the measured contact, and per joint (SDK
/// order) the angle, the target and the torque.
pub fn trace_csv(trace: &[TraceTick]) -> String {
    use crate::sim::FEET;
    let mut h = vec![
        "t",
        "cmd_vx",
        "cmd_vy",
        "cmd_wz",
        "vx",
        "vy",
        "wz",
        "base_z",
        "gait_index",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    for what in ["foot_z", "swing_target", "desired_contact", "contact"] {
        h.extend(FEET.iter().map(|f| format!("{what}_{f}")));
    }
    for what in ["q", "q_des", "tau"] {
        for f in FEET {
            h.extend(["hip", "thigh", "calf"].map(|j| format!("{what}_{f}_{j}")));
        }
    }
    let mut out = h.join(",") + "\n";
    for r in trace {
        let mut v = vec![
            r.t,
            r.cmd[0] as f64,
            r.cmd[1] as f64,
            r.cmd[2] as f64,
            r.vx,
            r.vy,
            r.wz,
            r.base_pos[2],
            r.gait_index,
        ];
        v.extend(r.foot_height);
        v.extend(r.footswing_target());
        v.extend(r.desired_contact);
        v.extend(r.measured_contact.map(|c| f64::from(u8::from(c))));
        v.extend(r.q);
        v.extend(r.q_des.map(f64::from));
        v.extend(r.torque);
        out += &v
            .iter()
            .map(|x| format!("{x:.5}"))
            .collect::<Vec<_>>()
            .join(",");
        out.push('\n');
    }
    out
}

/// Timing of the controller's side of each tick (physics excluded: on a robot that is the world).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timing {
    /// `Controller::step` alone [µs].
    pub controller_us: Percentiles,
    /// Read sensors + step + write targets [µs].
    pub tick_us: Percentiles,
    /// One control period of physics (4 MuJoCo steps + torques) [µs].
    pub physics_us: Percentiles,
    /// Ticks whose controller side took longer than the 20 ms period.
    pub deadline_misses: u64,
    /// Ticks whose targets were dropped on purpose (latency injection).
    pub dropped_ticks: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct RunResult {
    pub scenario: String,
    pub seconds: f64,
    pub seed: u64,
    pub metrics: Metrics,
    pub timing: Timing,
    /// When the robot fell [s], if it did.
    pub fell_at: Option<f64>,
    /// The controller's latched fault, if any.
    pub fault: Option<String>,
    /// Ticks on which the controller clamped a command to its trained range.
    pub clamped_ticks: u64,
    /// The action delay the run simulated [s].
    pub action_delay_s: f64,
    /// For a policy whose adaptation module estimates the body velocity
    /// (`wtw_core::policy::LATENT_WITH_VELOCITY`): the RMS error of its vx and vy estimates
    /// against the simulator's [m/s], over the ticks it ran. `None` for other policies.
    pub velocity_estimate_rms_m_s: Option<f64>,
    /// The same policy's mean estimated (vx, vy) [m/s] over the run: set against the measured
    /// means (`Metrics::mean_vx`, `mean_vy`) it shows the estimate's bias, which a policy that
    /// holds its estimate at the command would creep by.
    pub mean_velocity_estimate: Option<[f64; 2]>,
    #[serde(skip)]
    pub trace: Vec<TraceTick>,
    #[serde(skip)]
    pub video: Option<crate::video::VideoReport>,
    /// Frames shown in the viewer (0 without one).
    #[serde(skip)]
    pub viewer_frames: u64,
}

/// SDK foot order (FR, FL, RR, RL) from the controller's policy order (FL, FR, RL, RR).
fn sdk_feet(policy_order: [f64; 4]) -> [f64; 4] {
    [
        policy_order[1],
        policy_order[0],
        policy_order[3],
        policy_order[2],
    ]
}

/// How long the controller's side of one tick took [µs]: the step alone, and sensors to targets.
#[derive(Clone, Copy, Debug)]
pub struct TickTimes {
    pub step_us: f64,
    pub whole_us: f64,
}

/// The controller's side of one tick, the same for every robot and policy: the sensors as the
/// bridge gives them, the core controller's step, the targets to the drives — unless the link
/// drops them (`deliver` false: the drives keep the last ones). The physics side is
/// [`RobotSim::control_period`]; a tick is the one, then the other.
pub fn controller_tick<P, const F: usize, O, const N: usize>(
    sim: &mut RobotSim,
    controller: &mut Controller<P, F, O, N>,
    command: &Command,
    deliver: bool,
) -> Result<(wtw_core::JointTargets, TickTimes), String>
where
    P: Policy,
    O: wtw_core::observation::ObservationModel<N>,
{
    let t1 = Instant::now();
    let sensors = sim.read_sensors()?;
    let t2 = Instant::now();
    let targets = controller.step(&sensors, command);
    let step_us = t2.elapsed().as_secs_f64() * 1e6;
    if deliver {
        sim.write_targets(&targets)?;
    }
    let whole_us = t1.elapsed().as_secs_f64() * 1e6;
    Ok((targets, TickTimes { step_us, whole_us }))
}

/// Runs `policy` through the scenario.
pub fn run<P: Policy>(policy: P, cfg: &RunConfig) -> Result<RunResult, String> {
    let scenario = &cfg.scenario;
    let seconds = cfg.seconds.unwrap_or(scenario.seconds);
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0) {
        return Err(format!("seconds must be in (0, 3600], got {seconds}"));
    }
    let delay = cfg
        .action_delay_s
        .or(scenario.latency.action_delay_s)
        .or(cfg.policy_delay_s)
        .unwrap_or(0.0);
    let drop_p = cfg
        .drop_probability
        .unwrap_or(scenario.latency.drop_probability);
    if !(0.0..=1.0).contains(&drop_p) {
        return Err("drop probability must be in [0, 1]".into());
    }
    let mut sim = RobotSim::new(
        &scenario.terrain,
        SimOptions {
            actuator: cfg.actuator,
            action_delay_s: delay,
            noise: scenario.noise,
            seed: cfg.seed,
            physics: cfg.physics.clone(),
            ..SimOptions::default()
        },
    )?;
    let mut controller = Controller::<P, 30>::new(policy, GO1_WTW, cfg.controller)
        .map_err(|e| format!("controller: {e:?}"))?;
    // Seed 0 starts at rest in the layout's pose (the scenarios' and the acceptance runs'
    // start); any other seed from a start perturbed by it (`RobotSim::perturb_start`).
    if cfg.seed != 0 {
        sim.perturb_start(cfg.seed);
    }
    let mut drops = SplitMix64::new(cfg.seed ^ 0xd20b_7ee5);

    let ticks = (seconds / CONTROL_DT).round() as u64;
    let bar = progress_bar(cfg.progress && seconds >= 5.0, ticks);
    let mut acc = MetricsAccumulator::default();
    let mut trace = Vec::new();
    let (mut ctl_us, mut tick_us, mut phys_us) = (
        Vec::with_capacity(ticks as usize),
        Vec::with_capacity(ticks as usize),
        Vec::with_capacity(ticks as usize),
    );
    let mut timing = Timing::default();
    let mut clamped_ticks = 0;
    let (mut estimate_sq, mut estimates) = (0.0f64, 0u64);
    let mut estimate_sum = [0.0f64; 2];
    let mut fell_at = None;

    let mut recorder = match &cfg.video {
        Some(v) => Some(crate::video::VideoRecorder::new(
            &sim,
            v.clone(),
            CONTROL_DT,
        )?),
        None => None,
    };

    let mut viewer = if cfg.viewer {
        Some(crate::viewer::Viewer::open(&sim)?)
    } else {
        None
    };

    let first = controller.reset();
    sim.write_targets(&first)?;
    let mut cmd = effective_command(scenario, &cfg.overrides, 0.0)?;
    let mut desired = [1.0; 4];
    let mut gait_index = 0.0;

    for k in 0..ticks {
        let now = sim.time();
        sim.set_push(scenario.push_at(now));
        let first_tick_start = if k == 0 { f64::NEG_INFINITY } else { now };
        if let Some(mu) = scenario.friction_change_in(first_tick_start, now + CONTROL_DT) {
            sim.set_terrain_friction(mu)?;
        }
        let t0 = Instant::now();
        sim.control_period();
        phys_us.push(t0.elapsed().as_secs_f64() * 1e6);
        let truth = sim.truth();
        // The state the next tick observes, which its velocity estimate is about.
        let observed_velocity = [truth.base_lin_vel_body[0], truth.base_lin_vel_body[1]];

        let clamped = clamp_command(&GO1_WTW, &cmd).map(|c| c.0).unwrap_or(cmd);
        let measured = truth.foot_force.map(|f| f > CONTACT_FORCE_N);
        let sample = TickSample {
            cmd_vx: clamped.vx as f64,
            cmd_vy: clamped.vy as f64,
            cmd_wz: clamped.yaw_rate as f64,
            vx: truth.base_lin_vel_body[0],
            vy: truth.base_lin_vel_body[1],
            wz: truth.base_ang_vel_body[2],
            base_height: truth.base_pos[2],
            desired_contact: desired,
            foot_force: truth.foot_force,
            foot_speed: truth.foot_speed,
            foot_height: truth.foot_height,
            mech_power: truth.mech_power,
        };
        acc.add(&sample);
        if cfg.record_trace {
            let qpos = sim.qpos();
            trace.push(TraceTick {
                t: truth.time,
                cmd: clamped.to_array(),
                vx: sample.vx,
                vy: sample.vy,
                wz: sample.wz,
                base_pos: truth.base_pos,
                desired_contact: desired,
                measured_contact: measured,
                torque: truth.torque,
                q: std::array::from_fn(|j| qpos[7 + j]),
                q_des: sim.applied_targets().q_des,
                gait_index,
                foot_height: truth.foot_height,
            });
        }
        if let Some(v) = viewer.as_mut() {
            if !v.running() {
                break; // the window was closed
            }
            v.show(&mut sim, truth.time)?;
        }
        if let Some(rec) = recorder.as_mut().filter(|r| r.wants(k)) {
            rec.frame(
                &mut sim,
                &crate::video::Caption {
                    t: truth.time,
                    cmd_vx: sample.cmd_vx,
                    cmd_wz: sample.cmd_wz,
                    vx: sample.vx,
                    wz: sample.wz,
                    gait: gait_label(&clamped),
                    freq: f64::from(clamped.frequency),
                    contact: measured,
                    desired,
                },
            )?;
        }
        let qpos = sim.qpos();
        let rpy = rpy_from_quat([qpos[3], qpos[4], qpos[5], qpos[6]]);
        if truth.trunk_contact || rpy[0].abs() > FALL_TILT || rpy[1].abs() > FALL_TILT {
            fell_at = Some(truth.time);
            break;
        }
        if let Some(b) = &bar {
            b.set_position(k + 1);
        }

        // The controller's side of the tick.
        cmd = effective_command(scenario, &cfg.overrides, sim.time())?;
        let dropped = drop_p > 0.0 && drops.uniform() < drop_p;
        timing.dropped_ticks += u64::from(dropped);
        let (_, TickTimes { step_us, whole_us }) =
            controller_tick(&mut sim, &mut controller, &cmd, !dropped)?;
        ctl_us.push(step_us);
        tick_us.push(whole_us);
        if whole_us > DEADLINE_US {
            timing.deadline_misses += 1;
        }
        let report = controller.last_report();
        if report.clamped_commands.any() {
            clamped_ticks += 1;
        }
        if let Some([vx, vy, _]) = report.policy.velocity_estimate() {
            let estimate = [vx as f64, vy as f64];
            estimate_sq += (estimate[0] - observed_velocity[0]).powi(2)
                + (estimate[1] - observed_velocity[1]).powi(2);
            estimates += 2;
            estimate_sum[0] += estimate[0];
            estimate_sum[1] += estimate[1];
        }
        desired = sdk_feet(report.desired_contacts);
        gait_index = report.gait_index;
        if controller.fault().is_some() {
            // A latched fault puts the robot down (damping): the run ends there.
            fell_at = Some(sim.time());
            break;
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    timing.controller_us = Percentiles::of(&ctl_us);
    timing.tick_us = Percentiles::of(&tick_us);
    timing.physics_us = Percentiles::of(&phys_us);
    let survival = match fell_at {
        Some(t) => (t / seconds).min(1.0),
        None => 1.0,
    };
    let video = recorder.map(|r| r.finish()).transpose()?;
    Ok(RunResult {
        video,
        viewer_frames: viewer.as_ref().map(|v| v.frames()).unwrap_or(0),
        scenario: scenario.name.clone(),
        seconds,
        seed: cfg.seed,
        metrics: acc.finish(survival),
        timing,
        fell_at,
        fault: controller.fault().map(|f| format!("{f:?}")),
        clamped_ticks,
        velocity_estimate_rms_m_s: (estimates > 0).then(|| (estimate_sq / estimates as f64).sqrt()),
        mean_velocity_estimate: (estimates > 0).then(|| {
            let ticks = (estimates / 2) as f64;
            [estimate_sum[0] / ticks, estimate_sum[1] / ticks]
        }),
        action_delay_s: delay,
        trace,
    })
}

/// The preset a command's gait offsets are, or "mixed" between them.
fn gait_label(c: &Command) -> &'static str {
    wtw_core::gait::GaitPreset::ALL
        .into_iter()
        .find(|g| {
            let p = Command::IDLE_TROT.with_gait(*g);
            (p.phase, p.offset, p.bound) == (c.phase, c.offset, c.bound)
        })
        .map(|g| g.name())
        .unwrap_or("mixed")
}

fn effective_command(s: &Scenario, overrides: &CommandPatch, t: f64) -> Result<Command, String> {
    overrides
        .apply(&s.command_at(t)?)
        .map_err(|e| e.to_string())
}

fn progress_bar(show: bool, ticks: u64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !show || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(ticks);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} sim {bar:40} {pos}/{len} ticks ({per_sec}, eta {eta})",
    ) {
        bar.set_style(style);
    }
    Some(bar)
}
