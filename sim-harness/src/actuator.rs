//! Joint torque from the controller's targets, every physics step: the motor drivers' PD law, or
//! the WTW actuator network the published policy was trained against.

use std::sync::OnceLock;
use wtw_core::mlp::{Activation, ActuatorNet, Kernel, Network};
use wtw_core::types::{JointTargets, NUM_JOINTS};
use wtw_core::weights::{load_network, owned::OwnedTensors};

/// The WTW Go1 actuator network (TorchScript), `tests/data/go1/` (MIT, walk-these-ways).
const ACTUATOR_NET_PT: &[u8] =
    include_bytes!("../../tests/data/go1/wtw_actuator_net_unitree_go1.pt");

/// Which actuator model turns targets into torques.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorModel {
    /// τ = kp·(q_des − q) + kd·(qd_des − qd) + τ_ff, as the Go1 drivers run it.
    Pd,
    /// The WTW actuator network on [e_t, e_t−1, e_t−2, v_t, v_t−1, v_t−2], e = q − q_des.
    /// It was fitted to the real Go1 under kp 20 / kd 0.5, so it ignores the targets' gains.
    Net,
}

impl ActuatorModel {
    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "pd" => Ok(ActuatorModel::Pd),
            "net" | "actuator-net" => Ok(ActuatorModel::Net),
            other => Err(format!("unknown actuator model {other:?} (pd | net)")),
        }
    }

    /// The name [`ActuatorModel::parse`] reads (and the CLI's `--actuator` takes).
    pub fn name(self) -> &'static str {
        match self {
            ActuatorModel::Pd => "pd",
            ActuatorModel::Net => "net",
        }
    }
}

fn actuator_net() -> Result<&'static ActuatorNet<'static>, String> {
    static TENSORS: OnceLock<Result<OwnedTensors, String>> = OnceLock::new();
    static NET: OnceLock<Result<ActuatorNet<'static>, String>> = OnceLock::new();
    let tensors = TENSORS
        .get_or_init(|| {
            OwnedTensors::from_bytes(ACTUATOR_NET_PT).map_err(|e| format!("actuator net: {e}"))
        })
        .as_ref()
        .map_err(Clone::clone)?;
    NET.get_or_init(|| {
        load_network(
            &tensors.source(),
            "",
            Activation::Softsign,
            Kernel::detect(),
        )
        .map_err(|e| format!("actuator net: {e}"))
    })
    .as_ref()
    .map_err(Clone::clone)
}

/// Torque computation with the state the actuator network needs (two past errors/velocities).
#[derive(Clone, Debug)]
pub struct Actuators {
    model: ActuatorModel,
    torque_limit: f64,
    net: Option<&'static ActuatorNet<'static>>,
    /// [t−1, t−2] position errors and velocities, SDK order.
    err_hist: [[f32; NUM_JOINTS]; 2],
    vel_hist: [[f32; NUM_JOINTS]; 2],
    /// Physics steps per network evaluation: the network's memory is its last two 5 ms steps
    /// (the rate it was fitted at), so a finer physics step (the virtual bridge's 1 ms) holds
    /// each output that long instead of feeding it 1 ms histories.
    net_period: u32,
    /// Steps since the last evaluation, and its output (without τ_ff).
    since_eval: u32,
    held: [f64; NUM_JOINTS],
}

/// The step the actuator network was fitted at [s] (legged_gym's 200 Hz physics).
pub const NET_DT: f64 = 0.005;

/// Physics steps per network evaluation at `physics_dt`, or `None` if it does not divide
/// [`NET_DT`].
pub fn net_period(physics_dt: f64) -> Option<u32> {
    let period = (NET_DT / physics_dt).round();
    (period >= 1.0 && (period * physics_dt - NET_DT).abs() < 1e-9).then_some(period as u32)
}

impl Actuators {
    pub fn new(model: ActuatorModel, torque_limit: f64) -> Result<Self, String> {
        let net = match model {
            ActuatorModel::Pd => None,
            ActuatorModel::Net => Some(actuator_net()?),
        };
        Ok(Actuators {
            model,
            torque_limit,
            net,
            err_hist: [[0.0; NUM_JOINTS]; 2],
            vel_hist: [[0.0; NUM_JOINTS]; 2],
            net_period: 1,
            since_eval: 0,
            held: [0.0; NUM_JOINTS],
        })
    }

    /// Evaluates the network once per `NET_DT` when `torques` is called every `physics_dt`
    /// (which must divide it; anything else is refused).
    pub fn with_physics_dt(mut self, physics_dt: f64) -> Result<Self, String> {
        match (net_period(physics_dt), self.model) {
            (Some(period), _) => self.net_period = period,
            (None, ActuatorModel::Net) => {
                return Err(format!(
                    "the actuator network runs every {NET_DT} s: the physics step ({physics_dt} s) must divide it"
                ))
            }
            (None, ActuatorModel::Pd) => {}
        }
        Ok(self)
    }

    pub fn model(&self) -> ActuatorModel {
        self.model
    }

    /// The network's memory (errors and rates of the last two steps), for snapshots.
    pub fn memory(&self) -> [[[f32; NUM_JOINTS]; 2]; 2] {
        [self.err_hist, self.vel_hist]
    }

    /// Restores a [`Actuators::memory`]. The next call evaluates the network (a snapshot keeps
    /// the 5 ms histories, not the position within a hold: exact at the training model's 5 ms
    /// step, where every call evaluates).
    pub fn set_memory(&mut self, m: [[[f32; NUM_JOINTS]; 2]; 2]) {
        [self.err_hist, self.vel_hist] = m;
        self.since_eval = 0;
    }

    /// Clears the network's memory (the sim does at reset).
    pub fn reset(&mut self) {
        self.err_hist = [[0.0; NUM_JOINTS]; 2];
        self.vel_hist = [[0.0; NUM_JOINTS]; 2];
        self.since_eval = 0;
    }

    /// One network step: its output into `held`, and the errors and rates into its memory.
    fn evaluate(
        &mut self,
        net: &ActuatorNet<'static>,
        t: &JointTargets,
        q: &[f64; NUM_JOINTS],
        qd: &[f64; NUM_JOINTS],
    ) {
        for j in 0..NUM_JOINTS {
            let e = (q[j] - t.q_des[j] as f64) as f32;
            let v = qd[j] as f32;
            let x = [
                e,
                self.err_hist[0][j],
                self.err_hist[1][j],
                v,
                self.vel_hist[0][j],
                self.vel_hist[1][j],
            ];
            let mut y = [0.0f32; 1];
            // Input length is fixed by the types; an error cannot happen here.
            self.held[j] = if net.forward(&x, &mut y).is_ok() {
                y[0] as f64
            } else {
                0.0
            };
            self.err_hist[1][j] = self.err_hist[0][j];
            self.err_hist[0][j] = e;
            self.vel_hist[1][j] = self.vel_hist[0][j];
            self.vel_hist[0][j] = v;
        }
    }

    /// Torques [N·m], SDK order, clipped to ±torque_limit, for joint state q/qd (SDK order).
    pub fn torques(
        &mut self,
        t: &JointTargets,
        q: &[f64; NUM_JOINTS],
        qd: &[f64; NUM_JOINTS],
    ) -> [f64; NUM_JOINTS] {
        let lim = self.torque_limit;
        let tau = match (self.model, self.net) {
            (ActuatorModel::Net, Some(net)) => {
                if self.since_eval == 0 {
                    self.evaluate(net, t, q, qd);
                }
                self.since_eval = (self.since_eval + 1) % self.net_period;
                // The damping safe state (kp = 0) is not what the network was fitted to: use
                // the drivers' law there so a fault still means "sink slowly".
                if t.is_damping() {
                    pd(t, q, qd)
                } else {
                    std::array::from_fn(|j| self.held[j] + t.tau_ff[j] as f64)
                }
            }
            _ => pd(t, q, qd),
        };
        tau.map(|x| {
            if x.is_finite() {
                x.clamp(-lim, lim)
            } else {
                0.0
            }
        })
    }
}

fn pd(t: &JointTargets, q: &[f64; NUM_JOINTS], qd: &[f64; NUM_JOINTS]) -> [f64; NUM_JOINTS] {
    std::array::from_fn(|j| {
        t.kp[j] as f64 * (t.q_des[j] as f64 - q[j])
            + t.kd[j] as f64 * (t.qd_des[j] as f64 - qd[j])
            + t.tau_ff[j] as f64
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actuator_net_loads_and_resists_position_error() {
        let mut act = Actuators::new(ActuatorModel::Net, 33.5).unwrap();
        let mut t = JointTargets::damping(0.5);
        t.kp = [20.0; NUM_JOINTS];
        t.q_des = [0.1; NUM_JOINTS];
        let q = [0.0; NUM_JOINTS];
        let qd = [0.0; NUM_JOINTS];
        let mut tau = [0.0; NUM_JOINTS];
        for _ in 0..3 {
            tau = act.torques(&t, &q, &qd);
        }
        // A target above q must push q up (positive torque), like kp·0.1 = 2 N·m roughly.
        assert!(tau.iter().all(|&x| x > 0.2 && x < 10.0), "{tau:?}");
    }

    /// At a 1 ms physics step the network still sees 5 ms histories: five calls give the
    /// torque one call gives at 5 ms, held, and the next evaluation comes on the sixth.
    #[test]
    fn a_finer_physics_step_holds_the_network_output_for_its_5_ms() {
        let mut t = JointTargets::damping(0.5);
        t.kp = [20.0; NUM_JOINTS];
        t.q_des = [0.1; NUM_JOINTS];
        let (q0, q1) = ([0.0; NUM_JOINTS], [0.05; NUM_JOINTS]);
        let qd = [0.0; NUM_JOINTS];
        let mut coarse = Actuators::new(ActuatorModel::Net, 33.5)
            .unwrap()
            .with_physics_dt(0.005)
            .unwrap();
        let mut fine = Actuators::new(ActuatorModel::Net, 33.5)
            .unwrap()
            .with_physics_dt(0.001)
            .unwrap();
        let first = coarse.torques(&t, &q0, &qd);
        assert_eq!(fine.torques(&t, &q0, &qd), first);
        for _ in 0..4 {
            // The state moves within the 5 ms; the held output does not.
            assert_eq!(fine.torques(&t, &q1, &qd), first);
        }
        let second = coarse.torques(&t, &q1, &qd);
        assert_ne!(second, first);
        assert_eq!(fine.torques(&t, &q1, &qd), second);
        assert!(Actuators::new(ActuatorModel::Net, 33.5)
            .unwrap()
            .with_physics_dt(0.002)
            .is_err());
    }

    #[test]
    fn pd_clips_at_the_limit() {
        let mut act = Actuators::new(ActuatorModel::Pd, 33.5).unwrap();
        let mut t = JointTargets::damping(0.5);
        t.kp = [20.0; NUM_JOINTS];
        t.q_des[4] = 10.0;
        let tau = act.torques(&t, &[0.0; NUM_JOINTS], &[0.0; NUM_JOINTS]);
        assert_eq!(tau[4], 33.5);
        assert_eq!(tau[3], 0.0);
    }
}
