//! The robot's left–right mirror on observation frames, joint vectors and commands.
//!
//! The Go1 is (to within its URDF's small mass asymmetries) symmetric about its sagittal plane,
//! and so are the four WTW gaits: a history seen in a mirror is another history the policy
//! should handle, with the mirrored action as its answer. The trainer uses this to double its
//! data (`ppo.mirror`, `ppo.symmetry_coef`, sim-harness `docs/training.md`); the controller
//! mirrors only when it runs a [`Symmetrized`] policy.
//! It lives here, beside [`crate::observation`], because it depends on nothing but the frame
//! layout and the robot configuration, and there must be one copy of that layout.
//!
//! The mirror:
//! - gravity in the body frame: y negated (roll and yaw change sign, pitch does not);
//! - commands: vy, yaw rate and roll negated; the gait offsets θ1 and θ3 become −θ1 and −θ3
//!   (mod 1), θ2 stays. With the per-foot indices FL = g+θ1+θ2+θ3, FR = g+θ2, RL = g+θ3,
//!   RR = g+θ1 (`gait-clock.md` § 3), swapping left and right feet is the same schedule with
//!   (−θ1, θ2, −θ3) at the clock g + θ1 + θ3, so every preset maps to itself;
//! - joints (positions, velocities, both actions): FL ↔ FR and RL ↔ RR, hip abduction negated;
//! - the clock: FL ↔ FR, RL ↔ RR.
//!
//! This is exact only for a configuration whose default pose and joint limits are themselves
//! mirror images ([`is_mirror_symmetric`]); the Go1's are.

use crate::config::RobotConfig;
use crate::gait::wrap01;
use crate::observation::{layout, FRAME_LEN};
use crate::types::{NUM_COMMANDS, NUM_FEET, NUM_JOINTS};

/// The mirror partner of each foot (policy order FL, FR, RL, RR).
pub const MIRROR_FOOT: [usize; NUM_FEET] = [1, 0, 3, 2];
/// Sign of each joint of a leg (hip abduction, thigh, calf) under the mirror.
pub const MIRROR_JOINT_SIGN: [f32; 3] = [-1.0, 1.0, 1.0];

/// Commands (policy order) negated by the mirror: vy, yaw rate, roll.
const NEGATED_COMMANDS: [usize; 3] = [1, 2, 11];
/// Gait offsets (policy order) that become −θ mod 1: θ1 ("phase") and θ3 ("bound").
const WRAPPED_COMMANDS: [usize; 2] = [5, 7];

/// Whether the mirror changes command `k` (policy order): vy, yaw rate and roll are negated,
/// θ1 and θ3 wrapped; every other command is its own mirror.
pub fn mirror_changes_command(k: usize) -> bool {
    NEGATED_COMMANDS.contains(&k) || WRAPPED_COMMANDS.contains(&k)
}

/// −θ mod 1 in f32, in [0, 1): a tiny θ > 0 would otherwise round to 1.0.
fn negated_offset(theta: f64) -> f32 {
    let x = wrap01(-theta) as f32;
    if x >= 1.0 {
        0.0
    } else {
        x
    }
}

/// A joint vector in policy (sim) order, mirrored: legs swapped left ↔ right, hips negated.
pub fn mirror_joints(v: &[f32; NUM_JOINTS]) -> [f32; NUM_JOINTS] {
    let mut out = [0.0f32; NUM_JOINTS];
    for (leg, &partner) in MIRROR_FOOT.iter().enumerate() {
        for (k, &sign) in MIRROR_JOINT_SIGN.iter().enumerate() {
            out[3 * leg + k] = sign * v[3 * partner + k];
        }
    }
    out
}

/// A command vector (policy order, unscaled), mirrored.
pub fn mirror_command(c: &[f32; NUM_COMMANDS]) -> [f32; NUM_COMMANDS] {
    let mut out = *c;
    mirror_commands_in_place(&mut out, |_, theta| negated_offset(theta as f64));
    out
}

/// The one place that knows which commands the mirror changes: negates vy, yaw rate and roll,
/// and maps each gait offset through `offset(index, value)` (unscaled or scaled values alike).
fn mirror_commands_in_place(c: &mut [f32], offset: impl Fn(usize, f32) -> f32) {
    for &i in &NEGATED_COMMANDS {
        if let Some(x) = c.get_mut(i) {
            *x = -*x;
        }
    }
    for &i in &WRAPPED_COMMANDS {
        if let Some(x) = c.get_mut(i) {
            *x = offset(i, *x);
        }
    }
}

/// Per-foot values (policy order), mirrored: FL ↔ FR, RL ↔ RR.
pub fn mirror_feet<T: Copy>(v: &[T; NUM_FEET]) -> [T; NUM_FEET] {
    MIRROR_FOOT.map(|partner| v[partner])
}

/// True if the mirror maps the configuration onto itself: the default pose and the joint limits
/// (policy order) are mirror images, so `q − q_default` mirrors as `q` does.
pub fn is_mirror_symmetric(cfg: &RobotConfig) -> bool {
    let pose = mirror_joints(&cfg.default_pose);
    // Limits: the mirror of [lo, hi] on a negated joint is [−hi, −lo].
    let (lo, hi) = (mirror_joints(&cfg.q_min), mirror_joints(&cfg.q_max));
    (0..NUM_JOINTS).all(|i| {
        let negated = MIRROR_JOINT_SIGN[i % 3] < 0.0;
        let (want_lo, want_hi) = if negated {
            (hi[i], lo[i])
        } else {
            (lo[i], hi[i])
        };
        pose[i] == cfg.default_pose[i] && want_lo == cfg.q_min[i] && want_hi == cfg.q_max[i]
    })
}

/// One observation frame as the mirrored robot would observe it. Commands are unscaled with
/// `cfg.command_scales` before the offsets wrap, so any scale works.
pub fn mirror_frame(cfg: &RobotConfig, f: &[f32; FRAME_LEN]) -> [f32; FRAME_LEN] {
    let mut out = *f;
    out[layout::GRAVITY.start + 1] = -f[layout::GRAVITY.start + 1];
    // Offsets are unscaled before they wrap, so any scale works.
    mirror_commands_in_place(&mut out[layout::COMMANDS], |i, x| {
        let scale = cfg.command_scales.get(i).copied().unwrap_or(0.0);
        if scale != 0.0 && scale.is_finite() {
            (negated_offset(x as f64 / scale as f64) as f64 * scale as f64) as f32
        } else {
            x
        }
    });
    for range in [
        layout::DOF_POS,
        layout::DOF_VEL,
        layout::ACTIONS,
        layout::LAST_ACTIONS,
    ] {
        let mut v = [0.0f32; NUM_JOINTS];
        v.copy_from_slice(&f[range.clone()]);
        out[range].copy_from_slice(&mirror_joints(&v));
    }
    let mut clock = [0.0f32; NUM_FEET];
    clock.copy_from_slice(&f[layout::CLOCK]);
    out[layout::CLOCK].copy_from_slice(&mirror_feet(&clock));
    out
}

/// Mirrors every whole frame of a history in place (a trailing partial frame is left as is).
pub fn mirror_frames_in_place(cfg: &RobotConfig, frames: &mut [f32]) {
    for chunk in frames.chunks_exact_mut(FRAME_LEN) {
        let mut f = [0.0f32; FRAME_LEN];
        f.copy_from_slice(chunk);
        chunk.copy_from_slice(&mirror_frame(cfg, &f));
    }
}

/// A policy made exactly mirror-equivariant at inference: the mean of its answer at the history
/// and the mirror of its answer at the mirrored history, ½(π(h) + M·π(M·h)). Then π(M·h) =
/// M·π(h) for every h (M is an involution), so at a symmetric command the robot has no
/// preferred side whatever the weights learned; a policy that is already symmetric is
/// unchanged. The price is a second inference per tick and one `HIST`-value scratch copy on the
/// stack (8.4 kB for the 30-frame controller). The adaptation module's estimate (friction,
/// restitution: mirror-invariant) is averaged too. Why it exists: the campaign's policies drift
/// in yaw at zero yaw command and the mirror in training did not mend them (sim-harness
/// `docs/training.md`); whether the average of two asymmetric answers walks is measured there,
/// not assumed.
#[derive(Clone, Copy, Debug)]
pub struct Symmetrized<'c, P, const HIST: usize> {
    pub policy: P,
    pub cfg: &'c RobotConfig,
}

impl<'c, P: crate::policy::Policy, const HIST: usize> Symmetrized<'c, P, HIST> {
    /// `cfg` gives the command scales the mirror unscales with (the policy's robot).
    pub fn new(policy: P, cfg: &'c RobotConfig) -> Self {
        const {
            assert!(
                HIST.is_multiple_of(FRAME_LEN),
                "the history must be whole frames"
            );
            // A mismatch would otherwise show only as an InputLength error at the first tick.
            assert!(
                HIST == P::HISTORY_LEN,
                "HIST must be the wrapped policy's history length"
            );
        };
        Symmetrized { policy, cfg }
    }
}

impl<P: crate::policy::Policy, const HIST: usize> crate::policy::Policy
    for Symmetrized<'_, P, HIST>
{
    const HISTORY_LEN: usize = P::HISTORY_LEN;

    fn infer(
        &self,
        history: &[f32],
        out: &mut crate::policy::PolicyOutput,
    ) -> Result<(), crate::mlp::MlpError> {
        if history.len() != HIST || P::HISTORY_LEN != HIST {
            return Err(crate::mlp::MlpError::InputLength {
                expected: HIST,
                found: history.len(),
            });
        }
        self.policy.infer(history, out)?;
        let mut mirrored = [0.0f32; HIST];
        mirrored.copy_from_slice(history);
        mirror_frames_in_place(self.cfg, &mut mirrored);
        let mut at_mirror = crate::policy::PolicyOutput::default();
        self.policy.infer(&mirrored, &mut at_mirror)?;
        let back = mirror_joints(&at_mirror.actions);
        for (a, b) in out.actions.iter_mut().zip(back) {
            *a = 0.5 * (*a + b);
        }
        // The latent is reported in the world of `history`: the estimate at the mirror is
        // mirrored back (its lateral velocity negated) before the two are averaged.
        let len = out.latent_len;
        for (k, (a, b)) in out.latent.iter_mut().zip(at_mirror.latent).enumerate() {
            *a = 0.5 * (*a + crate::policy::latent_mirror_sign(k, len) * b);
        }
        Ok(())
    }

    fn warm(&self) {
        self.policy.warm()
    }
}

/// Blob tensor saying how a policy file is to be run (one f32): 0 as trained, 1 mirror-
/// symmetrized ([`Symmetrized`]). A file without it runs as trained. Why in the file: an export
/// chosen for what it does symmetrized must fly symmetrized wherever it is loaded (`wtw-sim`,
/// `wtw-go1`, the C ABI, the firmware), not only where an operator remembers a flag.
pub const META_INFERENCE: &str = "meta.inference";

/// How a policy is run: [`META_INFERENCE`]'s two values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Inference {
    /// The network's own answer.
    #[default]
    AsTrained,
    /// ½(π(h) + M·π(M·h)) ([`Symmetrized`]).
    Symmetrized,
}

impl Inference {
    /// The tensor's value.
    pub fn value(self) -> f32 {
        match self {
            Inference::AsTrained => 0.0,
            Inference::Symmetrized => 1.0,
        }
    }

    /// What `source` (a policy file) says: [`Inference::AsTrained`] without the tensor, an
    /// error when it is there twice, is not one f32, or is neither 0 nor 1 — a file that says
    /// something else is refused, not guessed at.
    pub fn from_source(
        source: &dyn crate::weights::TensorSource<'_>,
    ) -> Result<Self, crate::weights::WeightError> {
        use crate::weights::{meta_scalar, MetaError, WeightError};
        match meta_scalar(source, META_INFERENCE) {
            Ok(None) => Ok(Inference::AsTrained),
            Ok(Some(v)) if v == Inference::AsTrained.value() => Ok(Inference::AsTrained),
            Ok(Some(v)) if v == Inference::Symmetrized.value() => Ok(Inference::Symmetrized),
            Ok(Some(_)) => Err(WeightError::Format(
                "meta.inference must be 0 (as trained) or 1 (symmetrized)",
            )),
            Err(MetaError::Twice) => Err(WeightError::Format("meta.inference appears twice")),
            Err(MetaError::NotOneF32) => Err(WeightError::Format(
                "meta.inference must be one f32 value (shape [1])",
            )),
            Err(MetaError::Unreadable) => Err(WeightError::Format(
                "meta.inference cannot be ruled out: the file holds a tensor this reader cannot show",
            )),
        }
    }

    /// The two operator flags every runner has: `--symmetrize` forces the wrapper on,
    /// `--as-trained` off (the CLIs refuse both at once; here `symmetrize` wins), neither keeps
    /// the file's word. A runner reads the file first ([`Inference::from_source`]) and applies
    /// this after, so a flag overrides a well-formed mark, never a malformed one.
    pub fn forced(symmetrize: bool, as_trained: bool) -> Option<Inference> {
        match (symmetrize, as_trained) {
            (true, _) => Some(Inference::Symmetrized),
            (false, true) => Some(Inference::AsTrained),
            (false, false) => None,
        }
    }

    /// The mark as a policy-file tensor (`scripts/blob-set-meta.py --inference` writes the same).
    #[cfg(feature = "std")]
    pub fn to_tensor(self) -> crate::weights::owned::OwnedTensor {
        crate::weights::owned::OwnedTensor {
            name: META_INFERENCE.into(),
            shape: crate::weights::Shape::new(&[1]).unwrap_or_default(),
            data: std::vec![self.value()],
        }
    }
}

/// A policy run as [`Inference`] says, chosen at load time: one fixed-size type for either, so
/// the C ABI's handle and a firmware slot hold it without a heap or a second controller type.
#[derive(Clone, Copy, Debug)]
pub enum MaybeSymmetrized<'c, P, const HIST: usize> {
    AsTrained(P),
    Symmetrized(Symmetrized<'c, P, HIST>),
}

impl<'c, P: crate::policy::Policy, const HIST: usize> MaybeSymmetrized<'c, P, HIST> {
    /// `cfg` as for [`Symmetrized::new`] (used only when symmetrized).
    pub fn new(policy: P, inference: Inference, cfg: &'c RobotConfig) -> Self {
        match inference {
            Inference::AsTrained => MaybeSymmetrized::AsTrained(policy),
            Inference::Symmetrized => MaybeSymmetrized::Symmetrized(Symmetrized::new(policy, cfg)),
        }
    }

    pub fn inference(&self) -> Inference {
        match self {
            MaybeSymmetrized::AsTrained(_) => Inference::AsTrained,
            MaybeSymmetrized::Symmetrized(_) => Inference::Symmetrized,
        }
    }

    /// The network underneath.
    pub fn policy(&self) -> &P {
        match self {
            MaybeSymmetrized::AsTrained(p) => p,
            MaybeSymmetrized::Symmetrized(s) => &s.policy,
        }
    }
}

impl<P: crate::policy::Policy, const HIST: usize> crate::policy::Policy
    for MaybeSymmetrized<'_, P, HIST>
{
    const HISTORY_LEN: usize = P::HISTORY_LEN;

    fn infer(
        &self,
        history: &[f32],
        out: &mut crate::policy::PolicyOutput,
    ) -> Result<(), crate::mlp::MlpError> {
        match self {
            MaybeSymmetrized::AsTrained(p) => p.infer(history, out),
            MaybeSymmetrized::Symmetrized(s) => s.infer(history, out),
        }
    }

    fn warm(&self) {
        self.policy().warm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::{clock_input, GaitPreset, GaitTiming};
    use crate::observation::{build_frame, FrameInputs};
    use crate::types::{Command, SensorFrame};
    use crate::GO1_WTW;

    fn sample_values(seed: u32) -> impl FnMut() -> f32 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (s >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
        }
    }

    /// `mirror_changes_command` names exactly the commands `mirror_command` changes.
    #[test]
    fn mirror_changes_command_names_the_commands_the_mirror_changes() {
        for k in 0..NUM_COMMANDS {
            let changed = [0.3f32, 0.7].iter().any(|&v| {
                let mut c = [0.0f32; NUM_COMMANDS];
                c[k] = v;
                mirror_command(&c)[k] != v
            });
            assert_eq!(mirror_changes_command(k), changed, "command {k}");
        }
        assert_eq!(
            (0..NUM_COMMANDS)
                .filter(|&k| mirror_changes_command(k))
                .count(),
            5
        );
    }

    #[test]
    fn go1_is_mirror_symmetric_and_an_asymmetric_pose_is_not() {
        assert!(is_mirror_symmetric(&GO1_WTW));
        let mut cfg = GO1_WTW;
        cfg.default_pose[0] += 0.01;
        assert!(!is_mirror_symmetric(&cfg));
        let mut cfg = GO1_WTW;
        cfg.q_max[3] += 0.01; // FR hip
        assert!(!is_mirror_symmetric(&cfg));
    }

    #[test]
    fn the_mirror_is_an_involution() {
        let mut r = sample_values(7);
        for _ in 0..100 {
            let f: [f32; FRAME_LEN] = core::array::from_fn(|_| r());
            let mut f = f;
            // Gait offsets live in [0, 1).
            for i in WRAPPED_COMMANDS {
                f[layout::COMMANDS.start + i] = f[layout::COMMANDS.start + i].abs() * 0.999;
            }
            let back = mirror_frame(&GO1_WTW, &mirror_frame(&GO1_WTW, &f));
            for i in 0..FRAME_LEN {
                assert!(
                    (back[i] - f[i]).abs() < 1e-6,
                    "index {i}: {} vs {}",
                    back[i],
                    f[i]
                );
            }
        }
    }

    /// The frame the core builds from mirrored sensors, command, actions and clock is the mirror
    /// of the frame it builds from the originals: the mirror agrees with `build_frame`.
    #[test]
    fn mirroring_the_robot_mirrors_the_frame_build_frame_builds() {
        let cfg = GO1_WTW;
        let mut r = sample_values(11);
        for _ in 0..50 {
            let mut sensors = SensorFrame::at_rest(cfg.default_pose_sdk());
            sensors.rpy = [0.4 * r(), 0.3 * r(), 3.0 * r()];
            let q_sim: [f32; NUM_JOINTS] =
                core::array::from_fn(|i| cfg.default_pose[i] + 0.3 * r());
            let qd_sim: [f32; NUM_JOINTS] = core::array::from_fn(|_| 10.0 * r());
            sensors.q = cfg.to_sdk(&q_sim);
            sensors.qd = cfg.to_sdk(&qd_sim);
            let mut command = Command::IDLE_TROT.to_array();
            command[0] = r();
            command[1] = 0.5 * r();
            command[2] = r();
            command[11] = 0.2 * r();
            command[5] = 0.5 * (r() + 1.0) * 0.999;
            command[7] = 0.5 * (r() + 1.0) * 0.999;
            let actions: [f32; NUM_JOINTS] = core::array::from_fn(|_| 2.0 * r());
            let last: [f32; NUM_JOINTS] = core::array::from_fn(|_| 2.0 * r());
            let clock: [f32; NUM_FEET] = core::array::from_fn(|_| r());
            let frame = build_frame(
                &cfg,
                &sensors,
                &FrameInputs {
                    command: &command,
                    actions: &actions,
                    last_actions: &last,
                    clock: &clock,
                },
            );

            let mut mirrored = sensors;
            mirrored.rpy = [-sensors.rpy[0], sensors.rpy[1], -sensors.rpy[2]];
            mirrored.q = cfg.to_sdk(&mirror_joints(&q_sim));
            mirrored.qd = cfg.to_sdk(&mirror_joints(&qd_sim));
            let mirrored_frame = build_frame(
                &cfg,
                &mirrored,
                &FrameInputs {
                    command: &mirror_command(&command),
                    actions: &mirror_joints(&actions),
                    last_actions: &mirror_joints(&last),
                    clock: &mirror_feet(&clock),
                },
            );
            let want = mirror_frame(&cfg, &frame);
            for i in 0..FRAME_LEN {
                assert!(
                    (mirrored_frame[i] - want[i]).abs() <= 1e-6,
                    "index {i}: built {} vs mirrored {}",
                    mirrored_frame[i],
                    want[i]
                );
            }
        }
    }

    /// Swapping the feet of a gait's schedule is the schedule of the mirrored command at a shifted
    /// clock, for every preset and for offsets between them: the command mirror is right.
    #[test]
    fn the_mirrored_command_schedules_the_swapped_feet() {
        let mut timings: [GaitTiming; 8] = [GaitTiming::preset(GaitPreset::Trot); 8];
        for (k, g) in GaitPreset::ALL.iter().enumerate() {
            timings[k] = GaitTiming::preset(*g);
        }
        timings[4] = GaitTiming {
            phase: 0.3,
            offset: 0.1,
            bound: 0.7,
            duration: 0.5,
        };
        timings[5] = GaitTiming {
            phase: 0.9,
            offset: 0.45,
            bound: 0.2,
            duration: 0.4,
        };
        timings[6] = GaitTiming {
            phase: 0.25,
            offset: 0.75,
            bound: 0.0,
            duration: 0.6,
        };
        timings[7] = GaitTiming {
            phase: 0.0,
            offset: 0.2,
            bound: 0.35,
            duration: 0.5,
        };
        for t in timings {
            let mut c = [0.0f32; NUM_COMMANDS];
            c[5] = t.phase as f32;
            c[6] = t.offset as f32;
            c[7] = t.bound as f32;
            let m = mirror_command(&c);
            let mirrored = GaitTiming {
                phase: m[5] as f64,
                offset: m[6] as f64,
                bound: m[7] as f64,
                duration: t.duration,
            };
            for step in 0..50 {
                let g = step as f64 * 0.037;
                let shifted = g + t.phase + t.bound;
                let want = mirror_feet(&t.warped_foot_indices(g)).map(clock_input);
                let got = mirrored.warped_foot_indices(shifted).map(clock_input);
                for foot in 0..NUM_FEET {
                    assert!(
                        (got[foot] - want[foot]).abs() < 1e-5,
                        "{t:?} g {g} foot {foot}: {} vs {}",
                        got[foot],
                        want[foot]
                    );
                }
            }
        }
        // Every preset maps onto itself.
        for g in GaitPreset::ALL {
            let (p, o, b) = g.offsets();
            let mut c = [0.0f32; NUM_COMMANDS];
            c[5] = p;
            c[6] = o;
            c[7] = b;
            let m = mirror_command(&c);
            assert_eq!((m[5], m[6], m[7]), (p, o, b), "{}", g.name());
        }
    }

    #[test]
    fn a_tiny_offset_mirrors_into_the_unit_interval() {
        let mut c = [0.0f32; NUM_COMMANDS];
        c[5] = 1e-9;
        c[7] = f32::MIN_POSITIVE;
        let m = mirror_command(&c);
        assert!(
            (0.0..1.0).contains(&m[5]) && (0.0..1.0).contains(&m[7]),
            "{m:?}"
        );
    }

    #[test]
    fn joints_swap_legs_and_negate_hips() {
        let v: [f32; NUM_JOINTS] = core::array::from_fn(|i| i as f32 + 1.0);
        assert_eq!(
            mirror_joints(&v),
            [-4.0, 5.0, 6.0, -1.0, 2.0, 3.0, -10.0, 11.0, 12.0, -7.0, 8.0, 9.0]
        );
    }

    /// A deliberately lopsided linear "policy" on two frames: a fixed pseudo-random matrix, so it
    /// has no symmetry of its own.
    struct Lopsided;
    const TWO_FRAMES: usize = 2 * FRAME_LEN;
    impl crate::policy::Policy for Lopsided {
        const HISTORY_LEN: usize = TWO_FRAMES;
        fn infer(
            &self,
            h: &[f32],
            out: &mut crate::policy::PolicyOutput,
        ) -> Result<(), crate::mlp::MlpError> {
            let w = |j: usize, k: usize| (((j * 7919 + k * 104_729) % 211) as f32 / 105.0) - 1.0;
            for (j, a) in out.actions.iter_mut().enumerate() {
                *a = 0.1 * j as f32 + h.iter().enumerate().map(|(k, x)| w(j, k) * x).sum::<f32>();
            }
            // A latent with a velocity estimate ([friction, restitution, vx, vy, vz]).
            for (l, v) in out.latent.iter_mut().enumerate() {
                *v = h.iter().enumerate().map(|(k, x)| w(99 + l, k) * x).sum();
            }
            out.latent_len = crate::policy::LATENT_WITH_VELOCITY;
            Ok(())
        }
    }

    fn random_history(r: &mut impl FnMut() -> f32) -> [f32; TWO_FRAMES] {
        let mut h: [f32; TWO_FRAMES] = core::array::from_fn(|_| r());
        for frame in h.chunks_exact_mut(FRAME_LEN) {
            for i in WRAPPED_COMMANDS {
                frame[layout::COMMANDS.start + i] = frame[layout::COMMANDS.start + i].abs() * 0.999;
            }
        }
        h
    }

    /// ½(π(h) + M·π(M·h)) answers the mirrored history with the mirrored action, for a policy that
    /// does not (checked first, so the test cannot pass on a policy symmetric by accident), and
    /// reports the latent of the mirrored history mirrored: the same friction, restitution, vx
    /// and vz, the lateral velocity negated.
    #[test]
    fn a_symmetrized_policy_answers_the_mirror_with_the_mirror() {
        use crate::policy::{Policy, PolicyOutput};
        let sym = Symmetrized::<_, TWO_FRAMES>::new(Lopsided, &GO1_WTW);
        let mut r = sample_values(23);
        for _ in 0..20 {
            let h = random_history(&mut r);
            let mut hm = h;
            mirror_frames_in_place(&GO1_WTW, &mut hm);
            let (mut raw, mut raw_m) = (PolicyOutput::default(), PolicyOutput::default());
            Lopsided.infer(&h, &mut raw).unwrap();
            Lopsided.infer(&hm, &mut raw_m).unwrap();
            let lopsided = mirror_joints(&raw.actions)
                .iter()
                .zip(raw_m.actions)
                .any(|(a, b)| (a - b).abs() > 0.1);
            assert!(lopsided, "the test policy is symmetric by accident");

            let (mut out, mut out_m) = (PolicyOutput::default(), PolicyOutput::default());
            sym.infer(&h, &mut out).unwrap();
            sym.infer(&hm, &mut out_m).unwrap();
            let expected = mirror_joints(&out.actions);
            for j in 0..NUM_JOINTS {
                assert!(
                    (out_m.actions[j] - expected[j]).abs() < 1e-3,
                    "joint {j}: {} vs {}",
                    out_m.actions[j],
                    expected[j]
                );
            }
            assert_eq!(out.latent_len, crate::policy::LATENT_WITH_VELOCITY);
            let (mut raw_latent_mirrors, mut vy_changes) = (false, false);
            for k in 0..crate::policy::LATENT_WITH_VELOCITY {
                let sign = if k == 3 { -1.0 } else { 1.0 };
                assert!(
                    (out_m.latent[k] - sign * out.latent[k]).abs() < 1e-3,
                    "latent {k}: {} vs {}",
                    out_m.latent[k],
                    sign * out.latent[k]
                );
                raw_latent_mirrors |= (raw_m.latent[k] - sign * raw.latent[k]).abs() > 0.1;
                vy_changes |= k == 3 && out.latent[k].abs() > 1e-2;
            }
            assert!(
                raw_latent_mirrors,
                "the test latent is symmetric by accident"
            );
            assert!(vy_changes, "a zero vy cannot tell its sign");
        }
    }

    #[test]
    fn a_symmetrized_policy_refuses_a_history_of_the_wrong_length() {
        use crate::policy::{Policy, PolicyOutput};
        let sym = Symmetrized::<_, TWO_FRAMES>::new(Lopsided, &GO1_WTW);
        let mut out = PolicyOutput::default();
        let short = [0.0f32; FRAME_LEN];
        assert_eq!(
            sym.infer(&short, &mut out),
            Err(crate::mlp::MlpError::InputLength {
                expected: TWO_FRAMES,
                found: FRAME_LEN
            })
        );
    }
    /// The file's word decides: no tensor runs as trained, 0 and 1 are the two modes, and any
    /// other content is an error (never a guess).
    #[test]
    fn the_inference_tensor_is_read_strictly() {
        use crate::weights::{Shape, SliceTensors, TensorView};
        let one = |name: &'static str, data: &'static [f32]| TensorView {
            name,
            shape: Shape::new(&[data.len()]).unwrap(),
            data,
        };
        let other = one("body.0.weight", &[0.5]);
        let read = |t: &[TensorView<'static>]| match t {
            [a] => Inference::from_source(&SliceTensors { tensors: [*a] }),
            [a, b] => Inference::from_source(&SliceTensors { tensors: [*a, *b] }),
            _ => unreachable!(),
        };
        assert_eq!(read(&[other]), Ok(Inference::AsTrained));
        assert_eq!(
            read(&[other, one(META_INFERENCE, &[0.0])]),
            Ok(Inference::AsTrained)
        );
        assert_eq!(
            read(&[one(META_INFERENCE, &[1.0]), other]),
            Ok(Inference::Symmetrized)
        );
        assert_eq!(
            (Inference::AsTrained.value(), Inference::Symmetrized.value()),
            (0.0, 1.0)
        );
        assert_eq!(
            read(&[one(META_INFERENCE, &[-0.0])]),
            Ok(Inference::AsTrained)
        );
        // An operator's flag overrides a well-formed mark, never a malformed one.
        let sym = SliceTensors {
            tensors: [one(META_INFERENCE, &[1.0])],
        };
        assert_eq!(Inference::from_source(&sym), Ok(Inference::Symmetrized));
        // The flags: each forces its mode, neither keeps the file's word, and --symmetrize
        // wins the pair the CLIs refuse. (A malformed mark is refused before any flag counts:
        // hal-go1 `cli::a_malformed_inference_mark_is_refused_whatever_the_flags`.)
        assert_eq!(Inference::forced(true, false), Some(Inference::Symmetrized));
        assert_eq!(Inference::forced(false, true), Some(Inference::AsTrained));
        assert_eq!(Inference::forced(false, false), None);
        assert_eq!(Inference::forced(true, true), Some(Inference::Symmetrized));
        // A source that lists a tensor it cannot show: the mark could be that one.
        struct Holey;
        impl<'a> crate::weights::TensorSource<'a> for Holey {
            fn tensor_count(&self) -> usize {
                1
            }
            fn tensor(&self, _: usize) -> Option<TensorView<'a>> {
                None
            }
        }
        assert!(Inference::from_source(&Holey).is_err());
        // A misspelt mark is not read, but it is named for the loaders to warn about.
        use crate::weights::unknown_meta;
        let typo = SliceTensors {
            tensors: [one("meta.inferences", &[1.0]), other],
        };
        assert_eq!(Inference::from_source(&typo), Ok(Inference::AsTrained));
        assert_eq!(unknown_meta(&typo), Some("meta.inferences"));
        assert_eq!(unknown_meta(&sym), None);
        let condition = SliceTensors {
            tensors: [
                one("meta.train_actuator", &[1.0]),
                one("meta.train_action_delay_s", &[0.03]),
            ],
        };
        assert_eq!(unknown_meta(&condition), None);
        for bad in [
            &[one(META_INFERENCE, &[0.5])][..],
            &[one(META_INFERENCE, &[f32::NAN])],
            &[one(META_INFERENCE, &[f32::INFINITY])],
            &[one(META_INFERENCE, &[1.0, 1.0])],
            &[one(META_INFERENCE, &[])],
            &[one(META_INFERENCE, &[1.0]), one(META_INFERENCE, &[1.0])],
        ] {
            assert!(read(bad).is_err(), "{bad:?}");
        }
    }

    /// [`MaybeSymmetrized`] is the plain policy or [`Symmetrized`], output for output.
    #[test]
    fn maybe_symmetrized_is_one_or_the_other() {
        use crate::policy::{Policy, PolicyOutput};
        let mut r = sample_values(31);
        let plain =
            MaybeSymmetrized::<_, TWO_FRAMES>::new(Lopsided, Inference::AsTrained, &GO1_WTW);
        let sym =
            MaybeSymmetrized::<_, TWO_FRAMES>::new(Lopsided, Inference::Symmetrized, &GO1_WTW);
        assert_eq!(plain.inference(), Inference::AsTrained);
        assert_eq!(sym.inference(), Inference::Symmetrized);
        let reference = Symmetrized::<_, TWO_FRAMES>::new(Lopsided, &GO1_WTW);
        let h = random_history(&mut r);
        let run = |p: &dyn Fn(&mut PolicyOutput)| {
            let mut out = PolicyOutput::default();
            p(&mut out);
            out.actions
        };
        let a_plain = run(&|o| plain.infer(&h, o).unwrap());
        let a_sym = run(&|o| sym.infer(&h, o).unwrap());
        assert_eq!(a_plain, run(&|o| Lopsided.infer(&h, o).unwrap()));
        assert_eq!(a_sym, run(&|o| reference.infer(&h, o).unwrap()));
        assert_ne!(a_plain, a_sym, "the lopsided policy is its own mirror");
    }
}
