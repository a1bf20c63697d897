//! The four message types of the Walk These Ways Go1 bridge (`go1_gym_deploy/lcm_types/*.lcm`,
//! no package), declared in `.lcm` order and spelling. Fingerprints and sizes are derived at
//! compile time from these lists; tests check them against the `.lcm` files and lcm-gen's output.

use crate::lcm_message;

lcm_message! {
    /// Joint state, bridge → controller at 500 Hz on `leg_control_data`. SDK order FR, FL, RR, RL.
    /// The stock bridge fills only q, qd and tau_est; p, v and the int64 fields stay 0.
    pub struct LegControlData = "leg_control_data_lcmt" {
        q: float[12],
        qd: float[12],
        p: float[12],
        v: float[12],
        tau_est: float[12],
        timestamp_us: int64_t,
        id: int64_t,
        robot_id: int64_t,
    }
}

lcm_message! {
    /// IMU state, bridge → controller at 500 Hz on `state_estimator_data`. The stock bridge fills
    /// rpy, quat (w, x, y, z), omegaBody (gyro), aBody (accelerometer) and contact_estimate (raw
    /// foot force, FR, FL, RR, RL); everything else stays 0.
    pub struct StateEstimator = "state_estimator_lcmt" {
        p: float[3],
        vWorld: float[3],
        vBody: float[3],
        rpy: float[3],
        omegaBody: float[3],
        omegaWorld: float[3],
        quat: float[4],
        contact_estimate: float[4],
        aBody: float[3],
        aWorld: float[3],
        timestamp_us: int64_t,
        id: int64_t,
        robot_id: int64_t,
    }
}

lcm_message! {
    /// Remote-control state, bridge → controller at 500 Hz on `rc_command`. `mode` is latched by
    /// the bridge from the last face/d-pad button; knobs and two switches are never set.
    pub struct RcCommand = "rc_command_lcmt" {
        mode: int16_t,
        left_stick: float[2],
        right_stick: float[2],
        knobs: float[2],
        left_upper_switch: int16_t,
        left_lower_left_switch: int16_t,
        left_lower_right_switch: int16_t,
        right_upper_switch: int16_t,
        right_lower_left_switch: int16_t,
        right_lower_right_switch: int16_t,
    }
}

lcm_message! {
    /// PD + feed-forward targets, controller → bridge on `pd_plustau_targets`. The bridge uses
    /// q_des, qd_des, kp, kd and tau_ff (SDK order) and ignores the rest.
    pub struct PdTauTargets = "pd_tau_targets_lcmt" {
        q_des: double[12],
        qd_des: double[12],
        tau_ff: double[12],
        kp: double[12],
        kd: double[12],
        timestamp_us: int64_t,
        id: int64_t,
        robot_id: int64_t,
        se_contactState: double[4],
    }
}

/// The bridge's channel names.
pub mod channel {
    pub const LEG_CONTROL_DATA: &str = "leg_control_data";
    pub const STATE_ESTIMATOR_DATA: &str = "state_estimator_data";
    pub const RC_COMMAND: &str = "rc_command";
    pub const PD_PLUSTAU_TARGETS: &str = "pd_plustau_targets";
}

/// Which of the four types a bridge channel carries (the type follows from the channel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BridgeType {
    LegControlData,
    StateEstimator,
    RcCommand,
    PdTauTargets,
}

impl BridgeType {
    pub const ALL: [BridgeType; 4] = [
        BridgeType::StateEstimator,
        BridgeType::LegControlData,
        BridgeType::RcCommand,
        BridgeType::PdTauTargets,
    ];

    pub fn for_channel(name: &str) -> Option<BridgeType> {
        Some(match name {
            channel::LEG_CONTROL_DATA => BridgeType::LegControlData,
            channel::STATE_ESTIMATOR_DATA => BridgeType::StateEstimator,
            channel::RC_COMMAND => BridgeType::RcCommand,
            channel::PD_PLUSTAU_TARGETS => BridgeType::PdTauTargets,
            _ => return None,
        })
    }

    /// The type whose fingerprint starts `payload`, so a message on an unexpected channel can
    /// still be identified.
    pub fn for_fingerprint(payload: &[u8]) -> Option<BridgeType> {
        let fp = u64::from_be_bytes(payload.get(..8)?.try_into().ok()?);
        BridgeType::ALL.into_iter().find(|t| t.fingerprint() == fp)
    }

    pub const fn channel(self) -> &'static str {
        match self {
            BridgeType::LegControlData => channel::LEG_CONTROL_DATA,
            BridgeType::StateEstimator => channel::STATE_ESTIMATOR_DATA,
            BridgeType::RcCommand => channel::RC_COMMAND,
            BridgeType::PdTauTargets => channel::PD_PLUSTAU_TARGETS,
        }
    }

    pub const fn type_name(self) -> &'static str {
        match self {
            BridgeType::LegControlData => LegControlData::TYPE_NAME,
            BridgeType::StateEstimator => StateEstimator::TYPE_NAME,
            BridgeType::RcCommand => RcCommand::TYPE_NAME,
            BridgeType::PdTauTargets => PdTauTargets::TYPE_NAME,
        }
    }

    pub const fn fingerprint(self) -> u64 {
        match self {
            BridgeType::LegControlData => LegControlData::FINGERPRINT,
            BridgeType::StateEstimator => StateEstimator::FINGERPRINT,
            BridgeType::RcCommand => RcCommand::FINGERPRINT,
            BridgeType::PdTauTargets => PdTauTargets::FINGERPRINT,
        }
    }

    pub const fn encoded_size(self) -> usize {
        match self {
            BridgeType::LegControlData => LegControlData::ENCODED_SIZE,
            BridgeType::StateEstimator => StateEstimator::ENCODED_SIZE,
            BridgeType::RcCommand => RcCommand::ENCODED_SIZE,
            BridgeType::PdTauTargets => PdTauTargets::ENCODED_SIZE,
        }
    }

    pub fn from_type_name(name: &str) -> Option<BridgeType> {
        BridgeType::ALL.into_iter().find(|t| t.type_name() == name)
    }
}

/// One decoded bridge message of any of the four types (held by value: no allocation, and the
/// largest is 544 bytes).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BridgeMessage {
    LegControlData(LegControlData),
    StateEstimator(StateEstimator),
    RcCommand(RcCommand),
    PdTauTargets(PdTauTargets),
}

impl BridgeMessage {
    pub fn decode(
        ty: BridgeType,
        payload: &[u8],
    ) -> Result<BridgeMessage, crate::codec::DecodeError> {
        Ok(match ty {
            BridgeType::LegControlData => {
                BridgeMessage::LegControlData(LegControlData::decode(payload)?)
            }
            BridgeType::StateEstimator => {
                BridgeMessage::StateEstimator(StateEstimator::decode(payload)?)
            }
            BridgeType::RcCommand => BridgeMessage::RcCommand(RcCommand::decode(payload)?),
            BridgeType::PdTauTargets => BridgeMessage::PdTauTargets(PdTauTargets::decode(payload)?),
        })
    }

    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, crate::codec::EncodeError> {
        match self {
            BridgeMessage::LegControlData(m) => m.encode(buf),
            BridgeMessage::StateEstimator(m) => m.encode(buf),
            BridgeMessage::RcCommand(m) => m.encode(buf),
            BridgeMessage::PdTauTargets(m) => m.encode(buf),
        }
    }

    pub fn bridge_type(&self) -> BridgeType {
        match self {
            BridgeMessage::LegControlData(_) => BridgeType::LegControlData,
            BridgeMessage::StateEstimator(_) => BridgeType::StateEstimator,
            BridgeMessage::RcCommand(_) => BridgeType::RcCommand,
            BridgeMessage::PdTauTargets(_) => BridgeType::PdTauTargets,
        }
    }
}

// The documented constants (lcm-protocol.md § 1), checked at compile time as well as in tests.
const _: () = assert!(LegControlData::ENCODED_SIZE == 272);
const _: () = assert!(StateEstimator::ENCODED_SIZE == 160);
const _: () = assert!(RcCommand::ENCODED_SIZE == 46);
const _: () = assert!(PdTauTargets::ENCODED_SIZE == 544);
