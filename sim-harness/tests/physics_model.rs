//! The training physics model (`PhysicsModel::Training`): what it changes, that the same
//! policy scores alike on it and on the full model, and the physics-only ceiling measurement.

use wtw_sim::model::{PhysicsModel, Terrain};
use wtw_sim::physics_ceiling;
use wtw_sim::policy::PolicySpec;
use wtw_sim::runner::{run, RunConfig};
use wtw_sim::scenario::{CommandPatch, Scenario};
use wtw_sim::sim::{RobotSim, SimOptions};

fn sim(physics: PhysicsModel) -> RobotSim {
    RobotSim::new(
        &Terrain::default(),
        SimOptions {
            physics,
            ..SimOptions::default()
        },
    )
    .unwrap()
}

/// The training model keeps every geom and drops only robot–robot contact pairs (contype 2 /
/// conaffinity 1 on the robot, 1/1 on the terrain), with the pyramidal cone; the full model is
/// the derived MJCF unchanged. The training model also skips MuJoCo's mid-phase.
#[test]
fn training_model_filters_self_collisions_and_changes_the_cone() {
    let (full, training) = (sim(PhysicsModel::Full), sim(PhysicsModel::Training));
    let (mf, mt) = (full.model(), training.model());
    assert_eq!(mf.geom_contype().len(), mt.geom_contype().len());
    let bodies = mt.geom_bodyid();
    let trunk = training.trunk_body();
    for g in 0..mt.geom_contype().len() {
        let robot = bodies[g] as usize >= trunk;
        let (ct, ca) = (mt.geom_contype()[g], mt.geom_conaffinity()[g]);
        assert_eq!((ct, ca), if robot { (2, 1) } else { (1, 1) }, "geom {g}");
        assert_eq!((mf.geom_contype()[g], mf.geom_conaffinity()[g]), (1, 1));
        // Robot–terrain passes MuJoCo's filter, robot–robot does not.
        if robot {
            assert!(ct & 1 != 0 || 1 & ca != 0);
            assert!(ct & ca == 0);
        }
    }
    assert_ne!(mf.opt().cone, mt.opt().cone);
    assert_eq!(mt.opt().tolerance, 1e-6);
    assert_eq!(mf.opt().tolerance, 1e-8);
    // No mid-phase on the training model only (MuJoCo's mjDSBL_MIDPHASE bit).
    const MIDPHASE_OFF: i32 = 1 << 14;
    assert_eq!(mt.opt().disableflags & MIDPHASE_OFF, MIDPHASE_OFF);
    assert_eq!(mf.opt().disableflags & MIDPHASE_OFF, 0);
}

/// A policy trained on the full model (`policies/go1-trot-small`, the first default), 8 s of
/// trot at vx 0.5 at its training condition (PD, 20 ms), on both models: survival and the
/// tracking metrics within a few hundredths (measured: r_vx 0.975 / 0.976, r_wz 0.957 / 0.947,
/// mean vx 0.531 / 0.529 over 20 s).
#[test]
fn the_same_policy_scores_alike_on_both_models() {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/go1-trot-small/policy.wtwb"
    );
    let spec = PolicySpec::parse(file, None).unwrap();
    let trained = spec.trained().unwrap();
    let metrics = |physics: PhysicsModel| {
        let mut cfg =
            RunConfig::new(Scenario::load("trot").unwrap()).at_training_condition(trained);
        cfg.seconds = Some(8.0);
        cfg.overrides = CommandPatch {
            vx: Some(0.5),
            ..CommandPatch::default()
        };
        cfg.physics = physics;
        run(spec.policy().unwrap(), &cfg).unwrap().metrics
    };
    let (f, t) = (metrics(PhysicsModel::Full), metrics(PhysicsModel::Training));
    eprintln!(
        "full: vx {:.3} r_vx {:.3} r_wz {:.3} r_cf {:.3} | training: vx {:.3} r_vx {:.3} r_wz {:.3} r_cf {:.3}",
        f.mean_vx, f.r_vx, f.r_wz, f.r_cf, t.mean_vx, t.r_vx, t.r_wz, t.r_cf
    );
    assert_eq!((f.survival, t.survival), (1.0, 1.0));
    assert!((f.mean_vx - t.mean_vx).abs() < 0.05);
    assert!((f.r_vx - t.r_vx).abs() < 0.05);
    assert!((f.r_wz - t.r_wz).abs() < 0.05);
    assert!((f.r_cf - t.r_cf).abs() < 0.05);
}

#[test]
fn physics_ceiling_counts_its_steps_and_keeps_the_robot_up() {
    let r = physics_ceiling::measure(&PhysicsModel::Training, 2, 0.2).unwrap();
    assert_eq!(r.physics_steps, 2 * 10 * 4);
    assert!(r.physics_steps_per_s > 0.0 && r.mean_contacts > 0.5);
    assert!(r.final_height > 0.1, "{r:?}");
    assert!(physics_ceiling::measure(&PhysicsModel::Full, 0, 1.0).is_err());
    assert!(physics_ceiling::measure(&PhysicsModel::Full, 1, f64::NAN).is_err());
    let bad = PhysicsModel::Custom {
        option: "/><worldbody".into(),
    };
    assert!(physics_ceiling::measure(&bad, 1, 0.1).is_err());
}

/// The pyramidal cone without impratio 100 lets a standing robot's feet creep outward (the
/// reason the full model keeps the elliptic cone, docs/sim-harness.md); the training model keeps
/// impratio 100, and the zero-action stand holds as still as on the full model.
#[test]
fn the_training_model_stands_without_creep() {
    use wtw_sim::policy::Go1Policy;
    let mut cfg = RunConfig::new(Scenario::load("stand").unwrap());
    cfg.seconds = Some(20.0);
    cfg.record_trace = true;
    cfg.physics = PhysicsModel::Training;
    let r = run(Go1Policy::Zero, &cfg).unwrap();
    assert_eq!(r.metrics.survival, 1.0);
    let settled: Vec<&_> = r.trace.iter().filter(|t| t.t >= 2.0).collect();
    let (lo, hi) = settled.iter().fold((f64::MAX, f64::MIN), |(a, b), t| {
        (a.min(t.base_pos[2]), b.max(t.base_pos[2]))
    });
    eprintln!("training model stand: height after 2 s in [{lo:.4}, {hi:.4}] m");
    assert!(hi - lo < 0.005, "height varies {lo}..{hi}");
}
