//! Fixed-size MLP inference: layer sizes are const generics, activations live on the stack, and
//! weights are borrowed from wherever they are stored (a validated blob, a `static` array,
//! or a std loader's buffer). Nothing here allocates.
//!
//! A network is a chain of [`Hidden`] layers ending in an [`Output`] layer:
//! `Hidden<Linear<IN, H1>, Hidden<Linear<H1, H2>, Output<Linear<H2, OUT>>, H2>, H1>`; the type
//! aliases [`Mlp2`]…[`Mlp4`] spell that out. Storage types other than f32 plug in by
//! implementing [`Layer`]; the networks and the controller do not change.

pub mod kernel;

pub use kernel::Kernel;

use crate::weights::{TensorCursor, WeightError};

/// Activation between hidden layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    Identity,
    /// ELU with α = 1 (WTW adaptation module and body).
    Elu,
    /// x / (1 + |x|) (the WTW actuator network).
    Softsign,
}

impl Activation {
    pub fn apply(self, v: &mut [f32]) {
        match self {
            Activation::Identity => {}
            Activation::Elu => v.iter_mut().for_each(|x| {
                if *x <= 0.0 {
                    *x = libm::expm1f(*x);
                }
            }),
            Activation::Softsign => v.iter_mut().for_each(|x| *x /= 1.0 + libm::fabsf(*x)),
        }
    }
}

/// Errors from running a network (the only one: an input of the wrong total length).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MlpError {
    InputLength { expected: usize, found: usize },
}

/// One affine layer `y = W·x + b` with `W` of shape [OUT, IN].
pub trait Layer<const IN: usize, const OUT: usize> {
    /// Applies the layer to the input `head ‖ tail` (lengths summing to IN). The split lets the
    /// WTW body read `[history, latent]` without copying the 2100-value history.
    fn forward_split(&self, head: &[f32], tail: &[f32], y: &mut [f32; OUT])
        -> Result<(), MlpError>;
}

/// A network from IN inputs to OUT outputs.
pub trait Network<const IN: usize, const OUT: usize> {
    fn forward_split(&self, head: &[f32], tail: &[f32], y: &mut [f32; OUT])
        -> Result<(), MlpError>;

    fn forward(&self, x: &[f32; IN], y: &mut [f32; OUT]) -> Result<(), MlpError> {
        self.forward_split(x, &[], y)
    }

    /// Multiply-adds per call (for reports).
    fn macs(&self) -> usize;
}

/// Networks that can be loaded from a sequence of tensors (weight [OUT, IN], then bias [OUT],
/// per layer), with one activation between all hidden layers.
pub trait Load<'a>: Sized {
    fn load(
        src: &mut TensorCursor<'a, '_>,
        hidden: Activation,
        kernel: Kernel,
    ) -> Result<Self, WeightError>;
}

/// A dense f32 layer borrowing row-major weights.
#[derive(Clone, Copy, Debug)]
pub struct Linear<'a, const IN: usize, const OUT: usize> {
    weight: &'a [f32],
    bias: &'a [f32; OUT],
    kernel: Kernel,
}

impl<'a, const IN: usize, const OUT: usize> Linear<'a, IN, OUT> {
    /// `weight` is [OUT, IN] row-major (PyTorch layout). Fails unless it holds exactly OUT·IN values.
    pub fn new(
        weight: &'a [f32],
        bias: &'a [f32; OUT],
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        if weight.len() != IN * OUT {
            let expected = crate::weights::Shape {
                dims: [OUT, IN, 0, 0],
                rank: 2,
            };
            let found = crate::weights::Shape {
                dims: [weight.len(), 0, 0, 0],
                rank: 1,
            };
            return Err(WeightError::ShapeMismatch {
                index: 0,
                expected,
                found,
            });
        }
        Ok(Linear {
            weight,
            bias,
            kernel,
        })
    }

    pub fn weight(&self) -> &'a [f32] {
        self.weight
    }

    pub fn bias(&self) -> &'a [f32; OUT] {
        self.bias
    }

    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }
}

impl<const IN: usize, const OUT: usize> Layer<IN, OUT> for Linear<'_, IN, OUT> {
    fn forward_split(
        &self,
        head: &[f32],
        tail: &[f32],
        y: &mut [f32; OUT],
    ) -> Result<(), MlpError> {
        let found = head.len() + tail.len();
        if found != IN {
            return Err(MlpError::InputLength {
                expected: IN,
                found,
            });
        }
        self.kernel.matvec(self.weight, head, tail, self.bias, y);
        Ok(())
    }
}

impl<'a, const IN: usize, const OUT: usize> Load<'a> for Linear<'a, IN, OUT> {
    fn load(
        src: &mut TensorCursor<'a, '_>,
        _hidden: Activation,
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        let weight = src.take_f32(&[OUT, IN])?;
        let bias = src.take_f32(&[OUT])?;
        let bias: &'a [f32; OUT] = bias.try_into().map_err(|_| WeightError::Truncated)?;
        Linear::new(weight, bias, kernel)
    }
}

/// Owned weights of one layer in fixed arrays (e.g. in a `static` for firmware without a blob).
#[derive(Clone, Debug)]
pub struct OwnedLinear<const IN: usize, const OUT: usize> {
    pub weight: [[f32; IN]; OUT],
    pub bias: [f32; OUT],
}

impl<const IN: usize, const OUT: usize> OwnedLinear<IN, OUT> {
    pub fn view(&self, kernel: Kernel) -> Linear<'_, IN, OUT> {
        Linear {
            weight: self.weight.as_flattened(),
            bias: &self.bias,
            kernel,
        }
    }
}

/// The last layer of a network: an affine layer with no activation.
#[derive(Clone, Copy, Debug)]
pub struct Output<L> {
    pub layer: L,
}

impl<const IN: usize, const OUT: usize, L: Layer<IN, OUT>> Network<IN, OUT> for Output<L> {
    fn forward_split(
        &self,
        head: &[f32],
        tail: &[f32],
        y: &mut [f32; OUT],
    ) -> Result<(), MlpError> {
        self.layer.forward_split(head, tail, y)
    }
    fn macs(&self) -> usize {
        IN * OUT
    }
}

impl<'a, L: Load<'a>> Load<'a> for Output<L> {
    fn load(
        src: &mut TensorCursor<'a, '_>,
        hidden: Activation,
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        Ok(Output {
            layer: L::load(src, hidden, kernel)?,
        })
    }
}

/// A hidden layer of width H (affine + activation) followed by the rest of the network.
#[derive(Clone, Copy, Debug)]
pub struct Hidden<L, R, const H: usize> {
    pub layer: L,
    pub activation: Activation,
    pub rest: R,
}

impl<const IN: usize, const H: usize, const OUT: usize, L, R> Network<IN, OUT> for Hidden<L, R, H>
where
    L: Layer<IN, H>,
    R: Network<H, OUT>,
{
    fn forward_split(
        &self,
        head: &[f32],
        tail: &[f32],
        y: &mut [f32; OUT],
    ) -> Result<(), MlpError> {
        let mut h = [0.0f32; H];
        self.layer.forward_split(head, tail, &mut h)?;
        self.activation.apply(&mut h);
        self.rest.forward(&h, y)
    }
    fn macs(&self) -> usize {
        IN * H + self.rest.macs()
    }
}

impl<'a, L: Load<'a>, R: Load<'a>, const H: usize> Load<'a> for Hidden<L, R, H> {
    fn load(
        src: &mut TensorCursor<'a, '_>,
        hidden: Activation,
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        let layer = L::load(src, hidden, kernel)?;
        let rest = R::load(src, hidden, kernel)?;
        Ok(Hidden {
            layer,
            activation: hidden,
            rest,
        })
    }
}

/// IN → OUT (one affine layer).
pub type Mlp1<'a, const I: usize, const O: usize> = Output<Linear<'a, I, O>>;
/// IN → H1 → OUT.
pub type Mlp2<'a, const I: usize, const H1: usize, const O: usize> =
    Hidden<Linear<'a, I, H1>, Mlp1<'a, H1, O>, H1>;
/// IN → H1 → H2 → OUT.
pub type Mlp3<'a, const I: usize, const H1: usize, const H2: usize, const O: usize> =
    Hidden<Linear<'a, I, H1>, Mlp2<'a, H1, H2, O>, H1>;
/// IN → H1 → H2 → H3 → OUT.
pub type Mlp4<
    'a,
    const I: usize,
    const H1: usize,
    const H2: usize,
    const H3: usize,
    const O: usize,
> = Hidden<Linear<'a, I, H1>, Mlp3<'a, H1, H2, H3, O>, H1>;

/// The WTW adaptation module: history (2100) → 256 → 128 → latent (2), ELU.
pub type WtwAdaptation<'a> = Mlp3<'a, 2100, 256, 128, 2>;
/// The WTW body: [history, latent] (2102) → 512 → 256 → 128 → actions (12), ELU.
pub type WtwBody<'a> = Mlp4<'a, 2102, 512, 256, 128, 12>;
/// The WTW Go1 actuator network: [e_t, e_t−1, e_t−2, v_t, v_t−1, v_t−2] → 32 → 32 → τ, softsign.
pub type ActuatorNet<'a> = Mlp3<'a, 6, 32, 32, 1>;
