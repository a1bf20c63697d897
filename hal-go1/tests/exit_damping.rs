//! When the loop ends (Ctrl-C, --seconds, --max-ticks), the runner leaves the bridge commanding
//! damping, not the last pose at kp 20 (the bridge holds the last target forever, flaw F6).

use std::io;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};
use wtw_core::types::{Command, JointTargets, SensorFrame};
use wtw_hal_go1::lcm::PdTauTargets;
use wtw_hal_go1::rc::RcConfig;
use wtw_hal_go1::run_loop::{run_loop_with, BridgeInput, LoopConfig, ReadSensors, WriteTargets};
use wtw_hal_go1::runner::{ControlLaw, LawFault, Runner, RunnerConfig};

/// A bridge that sends nothing: the loop runs on its deadline alone.
struct Silent;
impl ReadSensors for Silent {
    fn read(&mut self, deadline: Instant) -> io::Result<Option<(BridgeInput, Instant)>> {
        std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
        Ok(None)
    }
}

#[derive(Default)]
struct Recorder(Vec<PdTauTargets>);
impl WriteTargets for Recorder {
    fn write(&mut self, t: &PdTauTargets) -> io::Result<()> {
        self.0.push(*t);
        Ok(())
    }
}

/// Holds the measured pose and counts warm-ups.
#[derive(Default)]
struct Hold {
    warmups: std::cell::Cell<u32>,
}
impl ControlLaw for Hold {
    fn reset(&mut self) -> JointTargets {
        JointTargets::damping(1.0)
    }
    fn step(&mut self, s: &SensorFrame, _: &Command) -> JointTargets {
        JointTargets {
            q_des: s.q,
            qd_des: [0.0; 12],
            kp: [20.0; 12],
            kd: [0.5; 12],
            tau_ff: [0.0; 12],
        }
    }
    fn fault(&self) -> Option<LawFault> {
        None
    }
    fn warm(&self) {
        self.warmups.set(self.warmups.get() + 1);
    }
}

#[test]
fn a_stopped_loop_publishes_damping_last() {
    let robot = wtw_core::GO1_WTW;
    let mut runner = Runner::new(
        RunnerConfig::from_robot(&robot),
        RcConfig::default(),
        Hold::default(),
    );
    let stop = Arc::new(AtomicBool::new(true)); // already asked to stop: zero control ticks
    let cfg = LoopConfig {
        stop: Some(stop),
        status: false,
        exit_damping_ticks: 3,
        period: Duration::from_millis(1),
        ..LoopConfig::default()
    };
    let mut out = Recorder::default();
    let report = run_loop_with(&mut Silent, &mut out, &mut runner, &cfg, |_| None).unwrap();
    assert_eq!(report.ticks, 0);
    assert_eq!(out.0.len(), 3);
    for t in &out.0 {
        assert!(t.kp.iter().all(|&k| k == 0.0), "kp {:?}", t.kp);
        assert!(t
            .kd
            .iter()
            .all(|&k| (k - robot.safe_kd as f64).abs() < 1e-9));
    }
}

#[test]
fn the_law_is_warmed_once_per_period_before_the_tick() {
    let robot = wtw_core::GO1_WTW;
    let mut runner = Runner::new(
        RunnerConfig::from_robot(&robot),
        RcConfig::default(),
        Hold::default(),
    );
    let cfg = LoopConfig {
        max_ticks: Some(5),
        status: false,
        exit_damping_ticks: 0,
        period: Duration::from_millis(5),
        grace: Duration::from_millis(1),
        warm_lead: Duration::from_millis(2),
        ..LoopConfig::default()
    };
    let report = run_loop_with(
        &mut Silent,
        &mut Recorder::default(),
        &mut runner,
        &cfg,
        |_| None,
    )
    .unwrap();
    assert_eq!(report.ticks, 5);
    // One warm-up per tick (the first tick may come before its warm-up time).
    assert!(
        (4..=5).contains(&report.warmups),
        "warmups {}",
        report.warmups
    );
}
