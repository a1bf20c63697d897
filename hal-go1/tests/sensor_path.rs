//! The robot's sensor path end to end, off the wire: the real LCM log of bridge traffic
//! (`tests/data/lcm/go1_sample.lcmlog`, recorded by lcm-logger) is decoded and fed through the
//! runner to the real controller (`core_law.rs`, the embedded default policy), and every frame
//! the controller builds while running is checked against one built here, independently, from
//! the spec (`observation-and-action.md` §§ 1–3, 7): gravity from the IMU's rpy by the explicit
//! rotation, the RC's commands times the reference scales, joint angles and velocities moved
//! from SDK order (FR, FL, RR, RL) to policy order (FL, FR, RL, RR) and offset/scaled. The
//! runner's sensor frame must carry the bridge's fields unchanged (omegaBody as the gyro,
//! contact_estimate as the foot forces, SDK order kept).

use wtw_core::controller::{Controller, ControllerOptions};
use wtw_core::policy::AnyShape;
use wtw_core::weights::owned::OwnedTensors;
use wtw_core::GO1_WTW;
use wtw_hal_go1::lcm::eventlog::LogReader;
use wtw_hal_go1::lcm::messages::channel;
use wtw_hal_go1::lcm::{LegControlData, RcCommand, StateEstimator};
use wtw_hal_go1::rc::RcConfig;
use wtw_hal_go1::runner::{Phase, Runner, RunnerConfig};

/// Policy leg k reads SDK leg POLICY_FROM_SDK[k] (FL ← 1, FR ← 0, RL ← 3, RR ← 2).
const POLICY_FROM_SDK: [usize; 4] = [1, 0, 3, 2];
/// The default pose in policy order (hip, thigh, calf per leg), `observation-and-action.md`.
const DEFAULT_POLICY: [f64; 12] = [
    0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5,
];
/// Command scales, § 2.
const COMMAND_SCALES: [f64; 15] = [
    2.0, 2.0, 0.25, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.15, 0.3, 0.3, 1.0, 1.0, 1.0,
];

/// Frame entries 0–41 (gravity, commands, joint angles, joint velocities) as the deploy builds
/// them: f64 arithmetic, one rounding to f32.
fn reference_frame(imu: &StateEstimator, leg: &LegControlData, cmd: &[f32; 15]) -> [f32; 42] {
    let mut f = [0.0f32; 42];
    let (r, p) = (f64::from(imu.rpy[0]), f64::from(imu.rpy[1]));
    // R = Rz(y)·Ry(p)·Rx(r); g_body = Rᵀ·(0, 0, −1) = −(R's third row) — yaw drops out.
    let g = [p.sin(), -p.cos() * r.sin(), -p.cos() * r.cos()];
    for k in 0..3 {
        f[k] = g[k] as f32;
    }
    for k in 0..15 {
        f[3 + k] = (f64::from(cmd[k]) * COMMAND_SCALES[k]) as f32;
    }
    for leg_i in 0..4 {
        for j in 0..3 {
            let policy = leg_i * 3 + j;
            let sdk = POLICY_FROM_SDK[leg_i] * 3 + j;
            f[18 + policy] = (f64::from(leg.q[sdk]) - DEFAULT_POLICY[policy]) as f32;
            f[30 + policy] = (f64::from(leg.qd[sdk]) * 0.05) as f32;
        }
    }
    f
}

#[test]
fn logged_bridge_state_reaches_the_controller_as_the_spec_frames() {
    let log = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data/lcm/go1_sample.lcmlog");
    let reader = LogReader::new(std::io::BufReader::new(std::fs::File::open(&log).unwrap()));
    let weights = OwnedTensors::from_bytes(wtw_core::default_policy::wtwb()).unwrap();
    let policy = AnyShape::load_modules(&weights.source(), &weights.source()).unwrap();
    let controller =
        Controller::<_, 30>::new(policy, GO1_WTW, ControllerOptions::default()).unwrap();
    let mut runner = Runner::new(
        RunnerConfig::from_robot(&GO1_WTW),
        RcConfig::default(),
        controller,
    );

    let (mut leg, mut imu) = (None, None);
    let mut t0 = None;
    let mut legs = 0u64;
    let mut checked = 0;
    let mut press_r2_at: Option<i64> = None;
    for ev in reader {
        let ev = ev.unwrap();
        let t = ev.utime - *t0.get_or_insert(ev.utime);
        match ev.channel.as_str() {
            channel::LEG_CONTROL_DATA => {
                let m = LegControlData::decode(&ev.data).unwrap();
                runner.on_leg(&m, t);
                leg = Some(m);
                legs += 1;
            }
            channel::STATE_ESTIMATOR_DATA => {
                let m = StateEstimator::decode(&ev.data).unwrap();
                runner.on_imu(&m, t);
                imu = Some(m);
            }
            channel::RC_COMMAND => {
                let mut rc = RcCommand::decode(&ev.data).unwrap();
                // The log's operator presses R2 once (calibrate); this test presses it again
                // once the runner waits to start, for 40 ms.
                if press_r2_at.is_some_and(|p| t >= p && t < p + 40_000) {
                    rc.right_lower_right_switch = 1;
                }
                runner.on_rc(&rc, t);
            }
            _ => continue,
        }
        // A control tick after every 10th leg message (the bridge's 500 Hz → 50 Hz).
        if ev.channel != channel::LEG_CONTROL_DATA || !legs.is_multiple_of(10) {
            continue;
        }
        let was_running = runner.phase() == Phase::Running;
        runner.tick(t, 1_797_150_478_000_000 + t);
        if matches!(runner.phase(), Phase::WaitStart { .. }) && press_r2_at.is_none() {
            press_r2_at = Some(t + 150_000); // after the log's own press is released
        }
        let (Some(l), Some(i)) = (leg, imu) else {
            continue;
        };
        // The runner's sensor frame: the bridge's fields, SDK order, unchanged.
        let s = runner.sensor_frame().unwrap();
        assert_eq!((s.q, s.qd, s.tau_est), (l.q, l.qd, l.tau_est));
        assert_eq!((s.rpy, s.quat, s.gyro), (i.rpy, i.quat, i.omegaBody));
        assert_eq!((s.accel, s.foot_force), (i.aBody, i.contact_estimate));
        if !(was_running && runner.phase() == Phase::Running) {
            continue;
        }
        let history = runner.law().history();
        let built = &history[history.len() - 70..][..42];
        let cmd = runner.rc().command().to_array();
        let want = reference_frame(&i, &l, &cmd);
        for k in 0..3 {
            assert!(
                (built[k] - want[k]).abs() <= 1e-7,
                "gravity[{k}] at {t} µs: {} vs {}",
                built[k],
                want[k]
            );
        }
        for k in 3..42 {
            assert_eq!(
                built[k].to_bits(),
                want[k].to_bits(),
                "frame[{k}] at {t} µs: {} vs {}",
                built[k],
                want[k]
            );
        }
        checked += 1;
    }
    // The log's stick pushes vx to 1.75 m/s from 0.5 s on, yaw follows a sine: the frames
    // checked carry moving commands, joints and attitude.
    assert!(checked >= 20, "only {checked} running frames checked");
}
