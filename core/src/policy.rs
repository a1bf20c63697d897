//! The policy: whatever maps the observation history to 12 actions. The controller sees only
//! this trait, so the weights' storage (blob, static arrays, f32/f16/int8) never reaches it.

use crate::mlp::{Activation, Kernel, MlpError, Network, Storage, WtwAdaptation, WtwBody, F16};
use crate::types::NUM_JOINTS;
use crate::weights::{load_network, module_prefix, TensorSource, WeightError};

/// Longest latent a policy may report: [`LATENT_WITH_VELOCITY`].
pub const MAX_LATENT: usize = LATENT_WITH_VELOCITY;

/// The latent of a module that also estimates the body velocity (the paper's estimator:
/// "body velocity and friction"; the published module estimates friction and restitution
/// only): [friction, restitution, vx, vy, vz], the velocity in the body frame ×
/// [`BODY_VELOCITY_SCALE`] (`sim-harness` trains it, `network.estimate_body_velocity`).
pub const LATENT_WITH_VELOCITY: usize = 5;

/// Scale of the estimated body velocity in the latent: 2.0, the observation's scale of the vx
/// and vy commands (`obs_scales.lin_vel`), so the network compares the two on one scale.
pub const BODY_VELOCITY_SCALE: f32 = 2.0;

/// The latent's entry that a left–right mirror negates (the lateral velocity, `vy`), for a
/// latent of `len` values: friction and restitution are mirror-invariant, as are vx and vz.
pub fn latent_mirror_sign(index: usize, len: usize) -> f32 {
    if len == LATENT_WITH_VELOCITY && index == 3 {
        -1.0
    } else {
        1.0
    }
}

/// One inference result.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PolicyOutput {
    /// Raw network outputs (before clipping), policy joint order.
    pub actions: [f32; NUM_JOINTS],
    /// The adaptation module's estimate (WTW: normalised friction, restitution; a
    /// velocity-estimating module adds vx, vy, vz: [`LATENT_WITH_VELOCITY`]).
    pub latent: [f32; MAX_LATENT],
    pub latent_len: usize,
}

impl PolicyOutput {
    pub fn latent(&self) -> &[f32] {
        &self.latent[..self.latent_len.min(MAX_LATENT)]
    }

    /// The body-frame velocity estimate [m/s] of a velocity-estimating module
    /// ([`LATENT_WITH_VELOCITY`], unscaled); `None` for any other latent.
    pub fn velocity_estimate(&self) -> Option<[f32; 3]> {
        match self.latent() {
            [_, _, vx, vy, vz] => Some([vx, vy, vz].map(|v| v / BODY_VELOCITY_SCALE)),
            _ => None,
        }
    }
}

pub trait Policy {
    /// Values of history the policy reads (frames × frame length).
    const HISTORY_LEN: usize;
    fn infer(&self, history: &[f32], out: &mut PolicyOutput) -> Result<(), MlpError>;

    /// Pulls the weights into the cache before the next `infer` (see `Network::warm`).
    fn warm(&self) {}
}

/// An adaptation module `A: history → latent` and a body `B: [history, latent] → actions`,
/// as WTW (`deploy_policy.py:62-67`): the history comes first, the latent last.
#[derive(Clone, Copy, Debug)]
pub struct AdaptedPolicy<A, B, const HIST: usize, const LAT: usize, const BODY_IN: usize> {
    pub adaptation: A,
    pub body: B,
}

impl<A, B, const HIST: usize, const LAT: usize, const BODY_IN: usize>
    AdaptedPolicy<A, B, HIST, LAT, BODY_IN>
where
    A: Network<HIST, LAT>,
    B: Network<BODY_IN, NUM_JOINTS>,
{
    pub fn new(adaptation: A, body: B) -> Self {
        const { assert!(HIST + LAT == BODY_IN && LAT <= MAX_LATENT) };
        AdaptedPolicy { adaptation, body }
    }
}

impl<A, B, const HIST: usize, const LAT: usize, const BODY_IN: usize> Policy
    for AdaptedPolicy<A, B, HIST, LAT, BODY_IN>
where
    A: Network<HIST, LAT>,
    B: Network<BODY_IN, NUM_JOINTS>,
{
    const HISTORY_LEN: usize = HIST;

    fn infer(&self, history: &[f32], out: &mut PolicyOutput) -> Result<(), MlpError> {
        let mut latent = [0.0f32; LAT];
        self.adaptation.forward_split(history, &[], &mut latent)?;
        self.body
            .forward_split(history, &latent, &mut out.actions)?;
        out.latent = [0.0; MAX_LATENT];
        let n = LAT.min(MAX_LATENT);
        out.latent[..n].copy_from_slice(&latent[..n]);
        out.latent_len = n;
        Ok(())
    }

    fn warm(&self) {
        self.adaptation.warm();
        self.body.warm();
    }
}

/// A body only (no adaptation module): `history → actions`.
#[derive(Clone, Copy, Debug)]
pub struct PlainPolicy<B, const HIST: usize> {
    pub body: B,
}

impl<B: Network<HIST, NUM_JOINTS>, const HIST: usize> Policy for PlainPolicy<B, HIST> {
    const HISTORY_LEN: usize = HIST;
    fn infer(&self, history: &[f32], out: &mut PolicyOutput) -> Result<(), MlpError> {
        out.latent_len = 0;
        self.body.forward_split(history, &[], &mut out.actions)
    }

    fn warm(&self) {
        self.body.warm()
    }
}

/// The published WTW policy with weights stored as `W` (f32, [`F16`] or i8 with row scales):
/// adaptation 2100 → 256 → 128 → 2, body 2102 → 512 → 256 → 128 → 12.
pub type WtwPolicyOf<'a, W> = AdaptedPolicy<WtwAdaptation<'a, W>, WtwBody<'a, W>, 2100, 2, 2102>;
/// The published WTW policy, f32 weights.
pub type WtwPolicy<'a> = WtwPolicyOf<'a, f32>;
/// The WTW policy with f16 weights (half the bytes; ≤ 1e-3 relative action error, see docs).
pub type WtwPolicyF16<'a> = WtwPolicyOf<'a, F16>;
/// The WTW policy with int8 weights and per-row scales (a quarter of the bytes).
pub type WtwPolicyI8<'a> = WtwPolicyOf<'a, i8>;

impl<'a, A, B, const HIST: usize, const LAT: usize, const BODY_IN: usize>
    AdaptedPolicy<A, B, HIST, LAT, BODY_IN>
where
    A: Network<HIST, LAT> + crate::mlp::Load<'a>,
    B: Network<BODY_IN, NUM_JOINTS> + crate::mlp::Load<'a>,
{
    /// Builds the policy (ELU networks) from two tensor sources (they may be the same source, with
    /// `adaptation.*` and `body.*` names, or two files whose names have no prefix). The weight
    /// tensors must be stored as `W` (int8: each followed by its row scales).
    pub fn load(
        adaptation: &dyn TensorSource<'a>,
        adaptation_prefix: &str,
        body: &dyn TensorSource<'a>,
        body_prefix: &str,
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        let a = load_network(adaptation, adaptation_prefix, Activation::Elu, kernel)?;
        let b = load_network(body, body_prefix, Activation::Elu, kernel)?;
        Ok(AdaptedPolicy::new(a, b))
    }

    /// Builds the policy from an adaptation and a body source, each loaded with the module
    /// prefix its names carry ([`module_prefix`]): two single-module files, one merged file
    /// given twice, or any mix.
    pub fn load_modules(
        adaptation: &dyn TensorSource<'a>,
        body: &dyn TensorSource<'a>,
    ) -> Result<Self, WeightError> {
        Self::load(
            adaptation,
            module_prefix(adaptation, "adaptation."),
            body,
            module_prefix(body, "body."),
            Kernel::detect(),
        )
    }

    /// Builds the policy from one source holding `adaptation.*` and `body.*` tensors (a blob).
    pub fn from_blob(blob: &dyn TensorSource<'a>) -> Result<Self, WeightError> {
        Self::load(blob, "adaptation.", blob, "body.", Kernel::detect())
    }
}

impl<'a, W: Storage> WtwPolicyOf<'a, W> {
    /// Builds the policy from two modules quantised at load time
    /// ([`OwnedTensors::to_f16`](crate::weights::owned::OwnedTensors::to_f16) /
    /// [`to_int8`](crate::weights::owned::OwnedTensors::to_int8), or `to_f32`), names with or
    /// without their module prefix.
    #[cfg(feature = "std")]
    pub fn from_quantized(
        adaptation: &'a crate::weights::owned::QuantizedTensors,
        body: &'a crate::weights::owned::QuantizedTensors,
    ) -> Result<Self, WeightError> {
        Self::load_modules(&adaptation.source(), &body.source())
    }
}

impl<'a> WtwPolicy<'a> {
    /// Builds the WTW policy from two std-loaded modules (any file format). Each module's tensor
    /// names may carry their prefix (`adaptation.*`, `body.*`) or none (upstream `.jit` files).
    #[cfg(feature = "std")]
    pub fn from_owned(
        adaptation: &'a crate::weights::owned::OwnedTensors,
        body: &'a crate::weights::owned::OwnedTensors,
    ) -> Result<Self, WeightError> {
        Self::load_modules(&adaptation.source(), &body.source())
    }
}

/// The WTW policy with the first (largest) layer of each network split across two threads
/// (feature `threads`; see [`crate::mlp::threads`]).
#[cfg(feature = "threads")]
pub type WtwPolicy2Threads<'a, 'w, W = f32> = AdaptedPolicy<
    crate::mlp::Hidden<
        crate::mlp::threads::Split<'w, crate::mlp::Linear<'a, 2100, 256, W>>,
        crate::mlp::Mlp2<'a, 256, 128, 2, W>,
        256,
    >,
    crate::mlp::Hidden<
        crate::mlp::threads::Split<'w, crate::mlp::Linear<'a, 2102, 512, W>>,
        crate::mlp::Mlp3<'a, 512, 256, 128, 12, W>,
        512,
    >,
    2100,
    2,
    2102,
>;

#[cfg(feature = "threads")]
impl<'a, W: Storage + Sync> WtwPolicyOf<'a, W> {
    /// The same policy with the first layer of the adaptation module and of the body split
    /// between this thread and `worker`.
    pub fn split_first_layers<'w>(
        self,
        worker: &'w crate::mlp::threads::Worker,
    ) -> WtwPolicy2Threads<'a, 'w, W> {
        use crate::mlp::{threads::Split, Hidden};
        let split = |layer| Split { layer, worker };
        let (a, b) = (self.adaptation, self.body);
        AdaptedPolicy::new(
            Hidden {
                layer: split(a.layer),
                activation: a.activation,
                rest: a.rest,
            },
            Hidden {
                layer: Split {
                    layer: b.layer,
                    worker,
                },
                activation: b.activation,
                rest: b.rest,
            },
        )
    }
}

/// A policy trained on the last `P::HISTORY_LEN` values of history run by a controller that keeps
/// `FULL` values (e.g. a 5-frame policy on the WTW 30-frame controller): it reads the newest
/// frames, the tail of the oldest-first window. The robot runner, simulator and LCM bridge then
/// need no second controller type for a reduced policy.
#[derive(Clone, Copy, Debug)]
pub struct RecentFrames<P, const FULL: usize>(pub P);

impl<P: Policy, const FULL: usize> Policy for RecentFrames<P, FULL> {
    const HISTORY_LEN: usize = FULL;

    fn infer(&self, history: &[f32], out: &mut PolicyOutput) -> Result<(), MlpError> {
        if history.len() != FULL || P::HISTORY_LEN > FULL {
            return Err(MlpError::InputLength {
                expected: FULL,
                found: history.len(),
            });
        }
        self.0.infer(&history[FULL - P::HISTORY_LEN..], out)
    }

    fn warm(&self) {
        self.0.warm()
    }
}

/// Frames of history the reduced ("small") configuration trains with.
pub const SMALL_FRAMES: usize = 5;
/// The reduced configuration the project trains on 2 cores (`sim-harness/configs/small.json`):
/// 5 × 70 history; adaptation 350 → 64 → 32 → 2, body 352 → 128 → 128 → 64 → 12, ELU. Load it
/// with [`AdaptedPolicy::from_blob`] / [`AdaptedPolicy::load_modules`].
pub type SmallPolicy<'a, W = f32> = AdaptedPolicy<
    crate::mlp::Mlp3<'a, 350, 64, 32, 2, W>,
    crate::mlp::Mlp4<'a, 352, 128, 128, 64, 12, W>,
    350,
    2,
    352,
>;

/// Frames of history the multi-gait configuration trains with (`sim-harness/configs/gaits.json`):
/// 0.3 s, enough for the policy to infer yaw rate (the observation has no gyro) from more than
/// a step of a 3 Hz gait. The issue-12 audit found 5 frames too short for that.
pub const SMALL15_FRAMES: usize = 15;
/// The multi-gait trained configuration: 15 × 70 history; adaptation 1050 → 64 → 32 → 2, body
/// 1052 → 128 → 128 → 64 → 12, ELU (the small shape's layers on a longer history).
pub type Small15Policy<'a, W = f32> = AdaptedPolicy<
    crate::mlp::Mlp3<'a, 1050, 64, 32, 2, W>,
    crate::mlp::Mlp4<'a, 1052, 128, 128, 64, 12, W>,
    1050,
    2,
    1052,
>;

/// The multi-gait configuration with a velocity estimate: [`Small15Policy`]'s layers, the
/// adaptation module estimating the body velocity too ([`LATENT_WITH_VELOCITY`]): adaptation
/// 1050 → 64 → 32 → 5, body 1055 → 128 → 128 → 64 → 12, ELU. The policy cannot observe how fast
/// it moves (no velocity in the observation), and the campaign's exports creep at a zero
/// command; a supervised estimate is what the paper's estimator gives its policy.
pub type Small15VelPolicy<'a, W = f32> = AdaptedPolicy<
    crate::mlp::Mlp3<'a, 1050, 64, 32, 5, W>,
    crate::mlp::Mlp4<'a, 1055, 128, 128, 64, 12, W>,
    1050,
    5,
    1055,
>;

/// Every policy shape the WTW 30-frame controller runs: the published one, or one the project's
/// trainer exports (on the newest 5 or 15 frames, the latter with or without a velocity
/// estimate). Chosen by the tensors' shapes at load time,
/// so a blob says its own shape and each variant is a fixed-size type (no heap).
#[derive(Clone, Copy, Debug)]
#[allow(clippy::large_enum_variant)] // copied once per run, never per tick
pub enum AnyShape<'a> {
    Wtw(WtwPolicy<'a>),
    Small(RecentFrames<SmallPolicy<'a>, 2100>),
    Small15(RecentFrames<Small15Policy<'a>, 2100>),
    Small15Vel(RecentFrames<Small15VelPolicy<'a>, 2100>),
}

/// No shape fits: why not, for each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoShapeFits {
    pub wtw: WeightError,
    pub small: WeightError,
    pub small15: WeightError,
    pub small15_velocity: WeightError,
}

impl core::fmt::Display for NoShapeFits {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "not the WTW shape ({}), the small 5-frame shape ({}), the 15-frame shape ({}) nor \
             the 15-frame shape with a velocity estimate ({})",
            self.wtw, self.small, self.small15, self.small15_velocity
        )
    }
}

impl<'a> AnyShape<'a> {
    /// The shape the tensors fit (module prefixes as in [`AdaptedPolicy::load_modules`]).
    // Load time only, once: every shape's reason is worth reporting whole.
    #[allow(clippy::result_large_err)]
    pub fn load_modules(
        adaptation: &dyn TensorSource<'a>,
        body: &dyn TensorSource<'a>,
    ) -> Result<Self, NoShapeFits> {
        let wtw = match WtwPolicy::load_modules(adaptation, body) {
            Ok(p) => return Ok(AnyShape::Wtw(p)),
            Err(e) => e,
        };
        let small = match SmallPolicy::<f32>::load_modules(adaptation, body) {
            Ok(p) => return Ok(AnyShape::Small(RecentFrames(p))),
            Err(e) => e,
        };
        let small15 = match Small15Policy::<f32>::load_modules(adaptation, body) {
            Ok(p) => return Ok(AnyShape::Small15(RecentFrames(p))),
            Err(e) => e,
        };
        Small15VelPolicy::<f32>::load_modules(adaptation, body)
            .map(|p| AnyShape::Small15Vel(RecentFrames(p)))
            .map_err(|small15_velocity| NoShapeFits {
                wtw,
                small,
                small15,
                small15_velocity,
            })
    }

    /// Frames of history the networks read (the newest ones of the controller's 30).
    pub fn frames(&self) -> usize {
        match self {
            AnyShape::Wtw(_) => 30,
            AnyShape::Small(_) => SMALL_FRAMES,
            AnyShape::Small15(_) | AnyShape::Small15Vel(_) => SMALL15_FRAMES,
        }
    }

    /// Whether the adaptation module estimates the body velocity ([`LATENT_WITH_VELOCITY`]).
    pub fn estimates_velocity(&self) -> bool {
        matches!(self, AnyShape::Small15Vel(_))
    }
}

impl Policy for AnyShape<'_> {
    const HISTORY_LEN: usize = 2100;

    fn infer(&self, history: &[f32], out: &mut PolicyOutput) -> Result<(), MlpError> {
        match self {
            AnyShape::Wtw(p) => p.infer(history, out),
            AnyShape::Small(p) => p.infer(history, out),
            AnyShape::Small15(p) => p.infer(history, out),
            AnyShape::Small15Vel(p) => p.infer(history, out),
        }
    }

    fn warm(&self) {
        match self {
            AnyShape::Wtw(p) => p.warm(),
            AnyShape::Small(p) => p.warm(),
            AnyShape::Small15(p) => p.warm(),
            AnyShape::Small15Vel(p) => p.warm(),
        }
    }
}
