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
        })
    }

    pub fn model(&self) -> ActuatorModel {
        self.model
    }

    /// The network's memory (errors and rates of the last two steps), for snapshots.
    pub fn memory(&self) -> [[[f32; NUM_JOINTS]; 2]; 2] {
        [self.err_hist, self.vel_hist]
    }

    /// Restores a [`Actuators::memory`].
    pub fn set_memory(&mut self, m: [[[f32; NUM_JOINTS]; 2]; 2]) {
        [self.err_hist, self.vel_hist] = m;
    }

    /// Clears the network's memory (the sim does at reset).
    pub fn reset(&mut self) {
        self.err_hist = [[0.0; NUM_JOINTS]; 2];
        self.vel_hist = [[0.0; NUM_JOINTS]; 2];
    }

    /// Torques [N·m], SDK order, clipped to ±torque_limit, for joint state q/qd (SDK order).
    pub fn torques(
        &mut self,
        t: &JointTargets,
        q: &[f64; NUM_JOINTS],
        qd: &[f64; NUM_JOINTS],
    ) -> [f64; NUM_JOINTS] {
        let lim = self.torque_limit;
        let mut tau = [0.0; NUM_JOINTS];
        match (self.model, self.net) {
            (ActuatorModel::Net, Some(net)) => {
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
                    let out = if net.forward(&x, &mut y).is_ok() {
                        y[0] as f64
                    } else {
                        0.0
                    };
                    tau[j] = out + t.tau_ff[j] as f64;
                    self.err_hist[1][j] = self.err_hist[0][j];
                    self.err_hist[0][j] = e;
                    self.vel_hist[1][j] = self.vel_hist[0][j];
                    self.vel_hist[0][j] = v;
                }
                // The damping safe state (kp = 0) is not what the network was fitted to: use
                // the drivers' law there so a fault still means "sink slowly".
                if t.is_damping() {
                    tau = pd(t, q, qd);
                }
            }
            _ => tau = pd(t, q, qd),
        }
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
