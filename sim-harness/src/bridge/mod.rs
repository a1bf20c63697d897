//! `wtw-sim bridge`: the simulated Go1 plays the robot bridge (`lcm_position`) over real LCM, so
//! `wtw-go1 run` (or the upstream Python deploy) can fly it exactly as it flies the robot.
//!
//! What it does, after the stock bridge (`lcm-protocol.md` § 2–5):
//! - every 2 ms of wall-clock time it publishes `state_estimator_data`, `leg_control_data` and
//!   `rc_command`, in that order, filled as the bridge fills them (SDK joint order; IMU rpy,
//!   quat w-x-y-z, gyro, accelerometer; raw foot forces in `contact_estimate` — here the MuJoCo
//!   touch sensors in N; every field the bridge leaves at 0 is 0);
//! - it applies each `pd_plustau_targets` whole (q_des, qd_des, kp, kd, tau_ff), through the
//!   SDK's Go1 `PositionLimit` range and a PowerProtect-like torque limit;
//! - from the first state tick until the first command it holds the measured pose at kp 20 /
//!   kd 0.5; then it holds the last command forever — **no watchdog, as the real bridge** —
//!   unless `watchdog_ms` is set (a safer bridge: damping after that long without a command);
//! - the remote is a script ([`rc_script`]): sticks, bumpers, face buttons (latched into `mode`)
//!   and injected faults; latency, jitter, loss, duplication and reordering per direction
//!   ([`link`]).
//!
//! Physics runs at 1 kHz under the drives' PD law (two MuJoCo steps per bridge tick), or under
//! the WTW actuator network (`actuator`, evaluated every 5 ms as it was fitted). The run
//! ends with a [`BridgeSummary`]: survival, command statistics, the latency the bridge sees
//! (state publish → the next command), and one entry per script phase measured from the
//! simulator's truth.

pub mod link;
pub mod rc_script;

use crate::actuator::ActuatorModel;
use crate::metrics::{classify_gait, step_frequency, Percentiles};
use crate::model::Terrain;
use crate::runner::{TraceTick, CONTACT_FORCE_N, FALL_TILT};
use crate::sim::{rpy_from_quat, RobotSim, SensorSource, SimOptions, TargetSink};
use link::{Link, LinkFaults, LinkStats};
use rc_script::RcScript;
use serde::Serialize;
use std::time::{Duration, Instant};
use wtw_core::config::{SDK_POSITION_LIMIT_MAX, SDK_POSITION_LIMIT_MIN};
use wtw_core::types::{JointTargets, NUM_JOINTS};
use wtw_core::GO1_WTW;
use wtw_lcm::messages::channel;
use wtw_lcm::transport::Lcm;
use wtw_lcm::url::UdpmUrl;
use wtw_lcm::{LegControlData, PdTauTargets, RcCommand, StateEstimator};

/// The bridge's loop period [s] (`lcm_position.cpp`: dt = 0.002).
pub const BRIDGE_DT: f64 = 0.002;

/// The runner's own share of the delay from a state to its command taking effect: the state's
/// age at the tick (up to one 2 ms bridge period) and the step (~0.1 ms) [ms]. (The actuator
/// network's 5 ms hold adds 0–4 ms more, as the training model's 5 ms step adds up to 5.)
pub const RUNNER_DELAY_MS: f64 = 2.0;

/// The drives and command latency [ms] that fly a policy at its training condition: its
/// actuator model, and its action delay less the runner's share.
pub fn drives_for(trained: &crate::policy::TrainingCondition) -> (ActuatorModel, f64) {
    (
        trained.actuator,
        (trained.action_delay_s * 1e3 - RUNNER_DELAY_MS).max(0.0),
    )
}
/// Bridge ticks per 50 Hz control period (metrics are sampled at this rate).
const TICKS_PER_SAMPLE: u64 = 10;
/// Peak torque of the Go1 drives [N·m] (hip, thigh, calf): PowerProtect level L limits each
/// joint to L/10 of it here. The SDK's own PowerProtect is closed source; this is a stand-in
/// that bounds effort the same way, not a copy.
pub const PEAK_TORQUE: [f64; 3] = [23.7, 23.7, 35.55];

/// Everything a bridge run needs.
#[derive(Clone, Debug)]
pub struct BridgeConfig {
    pub url: UdpmUrl,
    pub script: RcScript,
    /// Overrides the script's length [s].
    pub seconds: Option<f64>,
    /// MuJoCo step [s]; BRIDGE_DT must be a whole multiple of it.
    pub physics_dt: f64,
    /// Damp (kp 0, kd = the core's safe kd) after this long without a command. `None`: hold the
    /// last command forever, as the stock bridge does.
    pub watchdog_ms: Option<f64>,
    pub state_link: LinkFaults,
    pub command_link: LinkFaults,
    /// PowerProtect level 1–10 (the WTW bridge uses 9); 10 = no limit beyond the torque clip.
    pub power_level: u8,
    /// How the drives turn each command into torque: the PD law the command asks for, or the
    /// WTW actuator network (fitted to a real Go1's drives at kp 20 / kd 0.5; damping commands
    /// still get the PD law). A policy trained on the network flies its training condition
    /// only with it.
    pub actuator: ActuatorModel,
    pub terrain: Terrain,
    pub seed: u64,
    /// Record a trace for plots.
    pub record_trace: bool,
    pub progress: bool,
}

impl BridgeConfig {
    pub fn new(url: UdpmUrl, script: RcScript) -> Self {
        BridgeConfig {
            url,
            script,
            seconds: None,
            physics_dt: 0.001,
            watchdog_ms: None,
            state_link: LinkFaults::default(),
            command_link: LinkFaults::default(),
            power_level: 9,
            actuator: ActuatorModel::Pd,
            terrain: Terrain::default(),
            seed: 0,
            record_trace: false,
            progress: false,
        }
    }
}

/// One script phase, measured from the simulator's truth.
#[derive(Clone, Debug, Serialize)]
pub struct PhaseSummary {
    pub name: String,
    pub t0: f64,
    pub t1: f64,
    /// Means are taken from here to t1: the first second of a phase (half of a shorter one) is
    /// left out as the transient.
    pub measured_from: f64,
    /// Body-frame means [m/s, m/s, rad/s].
    pub mean_vx: f64,
    pub mean_vy: f64,
    pub mean_yaw_rate: f64,
    pub mean_height: f64,
    /// From the foot contacts (> 1 N): stand, trot, pace, bound, pronk or irregular.
    pub gait: String,
    /// Touchdowns per foot per second.
    pub step_hz: f64,
    /// Commands applied from `measured_from` to t1, and the fraction of them that were damping
    /// (kp = 0).
    pub commands: u64,
    pub damping_fraction: f64,
    /// max |q − default pose| over the joints at the phase's end [rad] (under kp 20 the
    /// measured pose sags from the target by ~0.4 rad while standing).
    pub pose_error_end: f64,
    /// max |q_des − default pose| of the targets applied at the phase's end [rad]: 0 when the
    /// runner holds the default pose.
    pub target_error_end: f64,
}

/// The run, as the bridge saw it.
#[derive(Clone, Debug, Serialize)]
pub struct BridgeSummary {
    /// Fraction of the run before the first fall (trunk on the ground or tilt > 1 rad).
    pub survival: f64,
    pub fell_at: Option<f64>,
    pub seconds: f64,
    pub ticks: u64,
    /// The drives' model the run used.
    pub actuator: ActuatorModel,
    /// Ticks that started more than one bridge period late (the machine could not keep up).
    pub late_ticks: u64,
    pub commands_received: u64,
    pub commands_undecodable: u64,
    /// Over the span from the first to the last command.
    pub command_rate_hz: f64,
    pub max_command_gap_ms: f64,
    pub first_command_at: Option<f64>,
    pub last_command_at: Option<f64>,
    /// First damping command (kp = 0 on every joint) received.
    pub first_damping_command_at: Option<f64>,
    /// Last leg_control_data publish → the next command received [µs].
    pub latency_us_p50: f64,
    pub latency_us_p99: f64,
    pub latency_us_max: f64,
    pub watchdog_ms: Option<f64>,
    /// When the last command took effect (bridge clock) — the watchdog counts from here.
    pub last_command_applied_at: Option<f64>,
    /// First time the watchdog damped, and how many silences it damped.
    pub watchdog_tripped_at: Option<f64>,
    pub watchdog_trips: u64,
    /// Physics steps in which the PowerProtect-like limit cut a torque.
    pub power_limited_steps: u64,
    pub state_link: LinkStats,
    pub command_link: LinkStats,
    pub phases: Vec<PhaseSummary>,
}

/// A control-rate sample of the truth.
#[derive(Clone, Copy, Debug)]
struct Sample {
    t: f64,
    vx: f64,
    vy: f64,
    wz: f64,
    height: f64,
    contact: [bool; 4],
    pose_error: f64,
    target_error: f64,
}

/// A command as it arrived.
#[derive(Clone, Copy, Debug)]
struct Arrival {
    t: f64,
    damping: bool,
}

/// The bridge's own hold (`lcm_position.cpp` init: kp 20, kd 0.5, the reference gains).
fn hold_targets(q: &[f32; NUM_JOINTS]) -> JointTargets {
    JointTargets {
        q_des: *q,
        qd_des: [0.0; NUM_JOINTS],
        kp: [GO1_WTW.kp; NUM_JOINTS],
        kd: [GO1_WTW.kd; NUM_JOINTS],
        tau_ff: [0.0; NUM_JOINTS],
    }
}

/// The command as the bridge hands it to the motors: narrowed to f32 (the SDK's motor command),
/// q_des through `PositionLimit`.
fn motor_command(pd: &PdTauTargets) -> JointTargets {
    let narrow = |a: &[f64; NUM_JOINTS]| a.map(|x| x as f32);
    let mut t = JointTargets {
        q_des: narrow(&pd.q_des),
        qd_des: narrow(&pd.qd_des),
        kp: narrow(&pd.kp),
        kd: narrow(&pd.kd),
        tau_ff: narrow(&pd.tau_ff),
    };
    for (j, q) in t.q_des.iter_mut().enumerate() {
        // NaN stays NaN (the sim's actuators then produce no torque for that joint).
        *q = q.clamp(SDK_POSITION_LIMIT_MIN[j % 3], SDK_POSITION_LIMIT_MAX[j % 3]);
    }
    t
}

/// The remote as the bridge publishes it.
fn rc_message(s: &rc_script::RcState) -> RcCommand {
    let b = |x: bool| i16::from(x);
    RcCommand {
        mode: s.mode,
        left_stick: s.left_stick,
        right_stick: s.right_stick,
        knobs: [0.0; 2],
        left_upper_switch: b(s.l1),
        left_lower_left_switch: b(s.l2),
        left_lower_right_switch: 0,
        right_upper_switch: b(s.r1),
        right_lower_left_switch: 0,
        right_lower_right_switch: b(s.r2),
    }
}

/// Runs the virtual bridge for the script's length (or `seconds`), in real time.
pub fn run_bridge(cfg: &BridgeConfig) -> Result<(BridgeSummary, Vec<TraceTick>), String> {
    let (substeps, seconds) = cfg.check()?;
    run_checked(cfg, substeps, seconds)
}

impl BridgeConfig {
    /// Everything checkable before the run: link faults, power level, physics step, watchdog,
    /// length.
    pub fn validate(&self) -> Result<(), String> {
        self.check().map(|_| ())
    }

    /// Validates; returns the physics substeps per bridge tick and the run's length.
    fn check(&self) -> Result<(u32, f64), String> {
        let cfg = self;
        cfg.state_link.validate("state link")?;
        cfg.command_link.validate("command link")?;
        if !(1..=10).contains(&cfg.power_level) {
            return Err(format!(
                "power level must be 1..10, got {}",
                cfg.power_level
            ));
        }
        let substeps = (BRIDGE_DT / cfg.physics_dt).round() as u32;
        if substeps == 0 || ((substeps as f64) * cfg.physics_dt - BRIDGE_DT).abs() > 1e-9 {
            return Err(format!(
                "the physics step ({} s) must divide the bridge period ({BRIDGE_DT} s)",
                cfg.physics_dt
            ));
        }
        if cfg.actuator == ActuatorModel::Net
            && crate::actuator::net_period(cfg.physics_dt).is_none()
        {
            return Err(format!(
                "--actuator net runs every {} s: the physics step ({} s) must divide it (e.g. --physics-hz 1000)",
                crate::actuator::NET_DT,
                cfg.physics_dt
            ));
        }
        if let Some(w) = cfg.watchdog_ms {
            if !(w.is_finite() && w > 0.0) {
                return Err("--watchdog-ms must be > 0".into());
            }
        }
        let seconds = cfg.seconds.unwrap_or(cfg.script.seconds);
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err("seconds must be > 0".into());
        }
        Ok((substeps, seconds))
    }
}

fn run_checked(
    cfg: &BridgeConfig,
    substeps: u32,
    seconds: f64,
) -> Result<(BridgeSummary, Vec<TraceTick>), String> {
    let mut sim = RobotSim::new(
        &cfg.terrain,
        SimOptions {
            physics_dt: cfg.physics_dt,
            actuator: cfg.actuator,
            seed: cfg.seed,
            ..SimOptions::default()
        },
    )?;
    if cfg.power_level < 10 {
        let f = f64::from(cfg.power_level) / 10.0;
        sim.set_joint_torque_limit(Some(std::array::from_fn(|j| f * PEAK_TORQUE[j % 3])));
    }
    let io = |e: std::io::Error| format!("LCM on {}: {e}", cfg.url);
    let mut lcm = Lcm::new(cfg.url).map_err(io)?;
    lcm.set_channel_filter(Some(&[channel::PD_PLUSTAU_TARGETS]));
    lcm.subscribe().map_err(io)?;

    let mut state_link: Link<Vec<u8>> = Link::new(cfg.state_link, cfg.seed ^ 0x5747_0001);
    let mut command_link: Link<(PdTauTargets, bool)> =
        Link::new(cfg.command_link, cfg.seed ^ 0x5747_0002);
    let default_pose = GO1_WTW.default_pose_sdk();
    let n_ticks = (seconds / BRIDGE_DT).round() as u64;
    let progress = if cfg.progress {
        indicatif::ProgressBar::new(n_ticks)
    } else {
        indicatif::ProgressBar::hidden()
    };
    progress.set_style(
        indicatif::ProgressStyle::with_template(
            "virtual Go1 {bar:30} {pos}/{len} ticks ({elapsed}) {msg}",
        )
        .map_err(|e| e.to_string())?,
    );

    let mut held: Option<JointTargets> = None; // the pose hold before the first command
    let mut command: Option<JointTargets> = None;
    let mut last_applied_at: Option<f64> = None;
    let mut watchdog_tripped_at = None;
    let mut watchdog_active = false;
    let mut watchdog_trips = 0u64;
    let mut arrivals: Vec<Arrival> = Vec::new();
    let mut applied: Vec<Arrival> = Vec::new();
    let mut latencies: Vec<f64> = Vec::new();
    let mut undecodable = 0u64;
    let mut last_leg_sent: Option<Instant> = None;
    let mut samples: Vec<Sample> = Vec::new();
    let mut trace = Vec::new();
    let mut fell_at = None;
    let mut late_ticks = 0u64;
    let mut buf = [0u8; 1024];

    let start = Instant::now();
    let since = |t: Instant| t.saturating_duration_since(start).as_secs_f64();
    for k in 0..n_ticks {
        let t = k as f64 * BRIDGE_DT;
        let due = start + Duration::from_secs_f64(t);
        if Instant::now() > due + Duration::from_secs_f64(BRIDGE_DT) {
            late_ticks += 1;
        }
        // Commands that arrive before this tick.
        loop {
            // At least a zero-length poll, so a late tick still drains the socket.
            let until = due.max(Instant::now() + Duration::from_micros(1));
            let Some(m) = lcm.recv_until(Some(until)).map_err(io)? else {
                break;
            };
            match PdTauTargets::decode(m.payload) {
                Ok(pd) => {
                    let at = since(m.received_at);
                    if let Some(sent) = last_leg_sent {
                        latencies.push(
                            m.received_at.saturating_duration_since(sent).as_secs_f64() * 1e6,
                        );
                    }
                    let damping = motor_command(&pd).is_damping();
                    arrivals.push(Arrival { t: at, damping });
                    command_link.send(at, (pd, damping));
                }
                Err(_) => undecodable += 1,
            }
        }
        let now_s = since(Instant::now()).max(t);
        for (pd, damping) in command_link.due(now_s) {
            command = Some(motor_command(&pd));
            last_applied_at = Some(now_s);
            // Applied from this tick on: stamped with the tick's time, the clock phases use.
            applied.push(Arrival { t, damping });
            watchdog_active = false;
        }

        // State at t, as the bridge publishes it.
        let faults = cfg.script.faults_at(t);
        let sensors = sim.read_sensors()?;
        if held.is_none() {
            held = Some(hold_targets(&sensors.q));
        }
        if !faults.state_silence {
            let imu = StateEstimator {
                rpy: sensors.rpy,
                omegaBody: sensors.gyro,
                quat: sensors.quat,
                contact_estimate: sensors.foot_force,
                aBody: sensors.accel,
                ..StateEstimator::default()
            };
            let mut leg = LegControlData {
                q: sensors.q,
                qd: sensors.qd,
                tau_est: sensors.tau_est,
                ..LegControlData::default()
            };
            if let Some(j) = faults.nan_joint {
                leg.q[j] = f32::NAN;
            }
            for (ch, n) in [
                (channel::STATE_ESTIMATOR_DATA, imu.encode(&mut buf)),
                (channel::LEG_CONTROL_DATA, leg.encode(&mut buf[256..])),
            ] {
                let n = n.map_err(|e| e.to_string())?;
                let payload = if ch == channel::LEG_CONTROL_DATA {
                    &buf[256..256 + n]
                } else {
                    &buf[..n]
                };
                let d = lcm.build_datagram(ch, payload).map_err(io)?;
                state_link.send(now_s, d);
            }
        }
        if !faults.rc_silence {
            let n = rc_message(&cfg.script.state_at(t))
                .encode(&mut buf)
                .map_err(|e| e.to_string())?;
            let d = lcm
                .build_datagram(channel::RC_COMMAND, &buf[..n])
                .map_err(io)?;
            state_link.send(now_s, d);
        }
        for d in state_link.due(now_s) {
            lcm.send_datagram(&d).map_err(io)?;
            // The leg message is the second channel name in the datagram; LC02 header is 8 bytes.
            if d.get(8..8 + channel::LEG_CONTROL_DATA.len())
                == Some(channel::LEG_CONTROL_DATA.as_bytes())
            {
                last_leg_sent = Some(Instant::now());
            }
        }

        // What the motors get this tick.
        let watchdog_expired = match (cfg.watchdog_ms, last_applied_at) {
            (Some(w), Some(at)) => now_s - at >= w / 1000.0,
            _ => false,
        };
        let targets = if watchdog_expired {
            if !watchdog_active {
                watchdog_active = true;
                watchdog_trips += 1;
                watchdog_tripped_at.get_or_insert(now_s);
            }
            JointTargets::damping(GO1_WTW.safe_kd)
        } else {
            match (&command, &held) {
                (Some(c), _) => *c,
                (None, Some(h)) => *h,
                (None, None) => hold_targets(&default_pose),
            }
        };
        sim.write_targets(&targets)?;
        for _ in 0..substeps {
            sim.physics_step();
        }

        if k % TICKS_PER_SAMPLE == TICKS_PER_SAMPLE - 1 {
            let truth = sim.truth();
            let qpos = sim.qpos();
            let rpy = rpy_from_quat([qpos[3], qpos[4], qpos[5], qpos[6]]);
            if fell_at.is_none()
                && (truth.trunk_contact || rpy[0].abs() > FALL_TILT || rpy[1].abs() > FALL_TILT)
            {
                fell_at = Some(truth.time);
            }
            let contact = truth.foot_force.map(|f| f > CONTACT_FORCE_N);
            let pose_error = (0..NUM_JOINTS)
                .map(|j| (qpos[7 + j] - f64::from(default_pose[j])).abs())
                .fold(0.0, f64::max);
            let target_error = (0..NUM_JOINTS)
                .map(|j| f64::from((targets.q_des[j] - default_pose[j]).abs()))
                .fold(0.0, f64::max);
            samples.push(Sample {
                target_error,
                t: truth.time,
                vx: truth.base_lin_vel_body[0],
                vy: truth.base_lin_vel_body[1],
                wz: truth.base_ang_vel_body[2],
                height: truth.base_pos[2],
                contact,
                pose_error,
            });
            if cfg.record_trace {
                trace.push(TraceTick {
                    t: truth.time,
                    cmd: [0.0; 15],
                    vx: truth.base_lin_vel_body[0],
                    vy: truth.base_lin_vel_body[1],
                    wz: truth.base_ang_vel_body[2],
                    base_pos: truth.base_pos,
                    desired_contact: [0.0; 4],
                    measured_contact: contact,
                    torque: truth.torque,
                    q: std::array::from_fn(|j| qpos[7 + j]),
                    q_des: targets.q_des,
                    gait_index: 0.0,
                    foot_height: truth.foot_height,
                });
            }
            progress.set_position(k + 1);
            progress.set_message(format!(
                "vx {:+.2} m/s, {} commands{}",
                truth.base_lin_vel_body[0],
                arrivals.len(),
                if fell_at.is_some() { ", FELL" } else { "" }
            ));
        }
    }
    progress.finish_and_clear();

    let gaps = arrivals
        .windows(2)
        .map(|w| (w[1].t - w[0].t) * 1000.0)
        .fold(0.0, f64::max);
    let span = match (arrivals.first(), arrivals.last()) {
        (Some(a), Some(b)) if b.t > a.t => b.t - a.t,
        _ => 0.0,
    };
    let lat = Percentiles::of(&latencies);
    let phases = cfg
        .script
        .phases()
        .into_iter()
        .filter(|p| p.t0 < seconds)
        .map(|p| summarise_phase(&p, seconds, &samples, &applied))
        .collect();
    let summary = BridgeSummary {
        survival: fell_at.map(|f| (f / seconds).min(1.0)).unwrap_or(1.0),
        fell_at,
        seconds,
        ticks: n_ticks,
        actuator: cfg.actuator,
        late_ticks,
        commands_received: arrivals.len() as u64,
        commands_undecodable: undecodable,
        command_rate_hz: if span > 0.0 {
            (arrivals.len() - 1) as f64 / span
        } else {
            0.0
        },
        max_command_gap_ms: gaps,
        first_command_at: arrivals.first().map(|a| a.t),
        last_command_at: arrivals.last().map(|a| a.t),
        first_damping_command_at: arrivals.iter().find(|a| a.damping).map(|a| a.t),
        latency_us_p50: lat.p50,
        latency_us_p99: lat.p99,
        latency_us_max: lat.max,
        watchdog_ms: cfg.watchdog_ms,
        last_command_applied_at: last_applied_at,
        watchdog_tripped_at,
        watchdog_trips,
        power_limited_steps: sim.torque_limited_steps(),
        state_link: state_link.stats(),
        command_link: command_link.stats(),
        phases,
    };
    Ok((summary, trace))
}

fn summarise_phase(
    p: &rc_script::Phase,
    seconds: f64,
    samples: &[Sample],
    applied: &[Arrival],
) -> PhaseSummary {
    let t1 = p.t1.min(seconds);
    let skip = (0.5 * (t1 - p.t0)).min(1.0);
    let from = p.t0 + skip;
    let window: Vec<&Sample> = samples.iter().filter(|s| s.t > from && s.t <= t1).collect();
    let mean = |f: &dyn Fn(&Sample) -> f64| {
        if window.is_empty() {
            0.0
        } else {
            window.iter().map(|s| f(s)).sum::<f64>() / window.len() as f64
        }
    };
    let contacts: Vec<[bool; 4]> = window.iter().map(|s| s.contact).collect();
    let cmds: Vec<&Arrival> = applied.iter().filter(|a| a.t > from && a.t <= t1).collect();
    let damping = cmds.iter().filter(|a| a.damping).count();
    PhaseSummary {
        name: p.name.clone(),
        t0: p.t0,
        t1,
        measured_from: from,
        mean_vx: mean(&|s| s.vx),
        mean_vy: mean(&|s| s.vy),
        mean_yaw_rate: mean(&|s| s.wz),
        mean_height: mean(&|s| s.height),
        gait: classify_gait(&contacts).to_string(),
        step_hz: step_frequency(&contacts, BRIDGE_DT * TICKS_PER_SAMPLE as f64),
        commands: cmds.len() as u64,
        damping_fraction: if cmds.is_empty() {
            0.0
        } else {
            damping as f64 / cmds.len() as f64
        },
        pose_error_end: window.last().map(|s| s.pose_error).unwrap_or(0.0),
        target_error_end: window.last().map(|s| s.target_error).unwrap_or(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_motor_command_is_the_message_through_the_sdk_position_limit() {
        let mut pd = PdTauTargets {
            kp: [20.0; 12],
            kd: [0.5; 12],
            ..PdTauTargets::default()
        };
        pd.q_des[0] = 2.0; // hip beyond +1.047
        pd.q_des[2] = -3.0; // calf beyond −2.721
        pd.q_des[4] = 1.0; // thigh inside
        pd.tau_ff[5] = 1.5;
        let t = motor_command(&pd);
        assert_eq!(t.q_des[0], 1.047);
        assert_eq!(t.q_des[2], -2.721);
        assert_eq!(t.q_des[4], 1.0);
        assert_eq!((t.kp[3], t.kd[3], t.tau_ff[5]), (20.0, 0.5, 1.5));
        assert!(!t.is_damping());
        let damping = PdTauTargets {
            kd: [2.0; 12],
            ..PdTauTargets::default()
        };
        assert!(motor_command(&damping).is_damping());
    }

    #[test]
    fn the_remote_fills_the_bridge_fields_only() {
        let s = rc_script::RcState {
            left_stick: [0.1, 0.2],
            right_stick: [-0.3, 0.4],
            mode: 3,
            r2: true,
            l2: false,
            r1: true,
            l1: true,
        };
        let m = rc_message(&s);
        assert_eq!(
            (m.mode, m.left_stick, m.right_stick),
            (3, [0.1, 0.2], [-0.3, 0.4])
        );
        assert_eq!(
            (
                m.right_lower_right_switch,
                m.right_upper_switch,
                m.left_upper_switch,
                m.left_lower_left_switch
            ),
            (1, 1, 1, 0)
        );
        assert_eq!(
            (
                m.knobs,
                m.left_lower_right_switch,
                m.right_lower_left_switch
            ),
            ([0.0; 2], 0, 0)
        );
    }
}
