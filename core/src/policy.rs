//! The policy: whatever maps the observation history to 12 actions. The controller sees only
//! this trait, so the weights' storage (blob, static arrays, f16/int8 later) never reaches it.

use crate::mlp::{Activation, Kernel, MlpError, Network, WtwAdaptation, WtwBody};
use crate::types::NUM_JOINTS;
use crate::weights::{load_network, TensorSource, WeightError};

/// Longest latent a policy may report.
pub const MAX_LATENT: usize = 4;

/// One inference result.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PolicyOutput {
    /// Raw network outputs (before clipping), policy joint order.
    pub actions: [f32; NUM_JOINTS],
    /// The adaptation module's estimate (WTW: normalised friction, restitution).
    pub latent: [f32; MAX_LATENT],
    pub latent_len: usize,
}

impl PolicyOutput {
    pub fn latent(&self) -> &[f32] {
        &self.latent[..self.latent_len.min(MAX_LATENT)]
    }
}

pub trait Policy {
    /// Values of history the policy reads (frames × frame length).
    const HISTORY_LEN: usize;
    fn infer(&self, history: &[f32], out: &mut PolicyOutput) -> Result<(), MlpError>;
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
}

/// The published WTW policy: adaptation 2100 → 256 → 128 → 2, body 2102 → 512 → 256 → 128 → 12.
pub type WtwPolicy<'a> = AdaptedPolicy<WtwAdaptation<'a>, WtwBody<'a>, 2100, 2, 2102>;

impl<'a> WtwPolicy<'a> {
    /// Builds the WTW policy from two tensor sources (they may be the same source, with
    /// `adaptation.*` and `body.*` names, or two files whose names have no prefix).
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

    /// Builds the WTW policy from two std-loaded modules (any file format). Each module's tensor
    /// names may carry their prefix (`adaptation.*`, `body.*`) or none (upstream `.jit` files).
    #[cfg(feature = "std")]
    pub fn from_owned(
        adaptation: &'a crate::weights::owned::OwnedTensors,
        body: &'a crate::weights::owned::OwnedTensors,
    ) -> Result<Self, WeightError> {
        Self::load(
            &adaptation.source(),
            adaptation.common_prefix("adaptation."),
            &body.source(),
            body.common_prefix("body."),
            Kernel::detect(),
        )
    }

    /// Builds the WTW policy from one blob holding `adaptation.*` and `body.*` tensors.
    pub fn from_blob(blob: &crate::weights::blob::Blob<'a>) -> Result<Self, WeightError> {
        Self::load(blob, "adaptation.", blob, "body.", Kernel::detect())
    }
}
