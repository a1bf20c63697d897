//! Fixed-size MLP inference: layer sizes are const generics, activations live on the stack, and
//! weights are borrowed from wherever they are stored (a validated blob, a `static` array,
//! or a std loader's buffer). Nothing here allocates.
//!
//! A network is a chain of [`Hidden`] layers ending in an [`Output`] layer:
//! `Hidden<Linear<IN, H1>, Hidden<Linear<H1, H2>, Output<Linear<H2, OUT>>, H2>, H1>`; the type
//! aliases [`Mlp2`]…[`Mlp4`] spell that out. The weights' storage type is the last parameter of
//! [`Linear`] and of every alias, f32 by default: `Mlp4<'a, …>` is f32, `Mlp4<'a, …, F16>` keeps
//! the weights as IEEE half floats and `Mlp4<'a, …, i8>` as int8 with one f32 scale per row.
//! Activations and accumulation are f32 in every case; the networks and the controller do not
//! change.

pub mod kernel;
#[cfg(feature = "threads")]
pub mod threads;

pub use kernel::{Kernel, F16};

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
            Activation::Elu => v.iter_mut().for_each(|x| *x = elu(*x)),
            Activation::Softsign => v.iter_mut().for_each(|x| *x /= 1.0 + libm::fabsf(*x)),
        }
    }
}

/// ELU(x) = x for x > 0, e^x − 1 otherwise, with `expm1f` as PyTorch computes it.
///
/// A faster branch-free polynomial version (within 2e-7 of `expm1f`) was tried and reverted: it
/// saved no measurable time per tick, and closed-loop policies are chaotic enough that a 1e-7
/// change in activations moved the Go2 reference turning run's mean yaw rate by 0.06 rad/s.
#[inline]
pub fn elu(x: f32) -> f32 {
    if x > 0.0 {
        x
    } else {
        libm::expm1f(x)
    }
}

/// Errors from running a network (the only one: an input of the wrong total length).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MlpError {
    InputLength { expected: usize, found: usize },
}

/// `Err` unless the split input `head ‖ tail` has exactly `expected` values.
pub(crate) fn check_input_len(expected: usize, head: &[f32], tail: &[f32]) -> Result<(), MlpError> {
    let found = head.len() + tail.len();
    if found == expected {
        Ok(())
    } else {
        Err(MlpError::InputLength { expected, found })
    }
}

/// One affine layer `y = W·x + b` with `W` of shape [OUT, IN].
pub trait Layer<const IN: usize, const OUT: usize> {
    /// Applies the layer to the input `head ‖ tail` (lengths summing to IN). The split lets the
    /// WTW body read `[history, latent]` without copying the 2100-value history.
    fn forward_split(&self, head: &[f32], tail: &[f32], y: &mut [f32; OUT])
        -> Result<(), MlpError>;

    /// Reads one value per cache line of the weights, so the next call finds them cached
    /// (a runner calls this while it waits for the next state; see [`Network::warm`]).
    fn warm(&self) {}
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

    /// Pulls every layer's weights into the cache ahead of a call: a tick's 7.3 MB do not stay
    /// cached between 50 Hz ticks, and streaming them while idle takes them off the critical path.
    fn warm(&self) {}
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

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for super::F16 {}
    impl Sealed for i8 {}
}

/// How a layer stores its weights: `f32`, [`F16`], or `i8` (with per-row f32 scales).
pub trait Storage: Copy + core::fmt::Debug + 'static + sealed::Sealed {
    /// Whether the layer carries one f32 scale per output row (int8).
    const SCALED: bool;
    /// Takes the next weight tensor of shape `dims` in this storage type.
    fn take<'a>(src: &mut TensorCursor<'a, '_>, dims: &[usize]) -> Result<&'a [Self], WeightError>;
    /// `y = bias + scales ⊙ (rows · (head ‖ tail))` (scales ignored unless [`Storage::SCALED`]).
    fn matvec(
        kernel: Kernel,
        rows: &[Self],
        scales: &[f32],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
    );
}

impl Storage for f32 {
    const SCALED: bool = false;
    fn take<'a>(src: &mut TensorCursor<'a, '_>, dims: &[usize]) -> Result<&'a [Self], WeightError> {
        src.take_f32(dims)
    }
    fn matvec(
        k: Kernel,
        rows: &[f32],
        _: &[f32],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
    ) {
        k.matvec(rows, head, tail, bias, y)
    }
}

impl Storage for F16 {
    const SCALED: bool = false;
    fn take<'a>(src: &mut TensorCursor<'a, '_>, dims: &[usize]) -> Result<&'a [Self], WeightError> {
        src.take_f16(dims)
    }
    fn matvec(
        k: Kernel,
        rows: &[F16],
        _: &[f32],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
    ) {
        k.matvec_f16(rows, head, tail, bias, y)
    }
}

impl Storage for i8 {
    const SCALED: bool = true;
    fn take<'a>(src: &mut TensorCursor<'a, '_>, dims: &[usize]) -> Result<&'a [Self], WeightError> {
        src.take_i8(dims)
    }
    fn matvec(
        k: Kernel,
        rows: &[i8],
        scales: &[f32],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
    ) {
        k.matvec_i8(rows, scales, head, tail, bias, y)
    }
}

fn length_error(expected_dims: [usize; 2], found: usize) -> WeightError {
    WeightError::ShapeMismatch {
        index: 0,
        expected: crate::weights::Shape {
            dims: [expected_dims[0], expected_dims[1], 0, 0],
            rank: 2,
        },
        found: crate::weights::Shape {
            dims: [found, 0, 0, 0],
            rank: 1,
        },
    }
}

/// A dense layer borrowing row-major weights of storage type `W` (f32 unless named).
#[derive(Clone, Copy, Debug)]
pub struct Linear<'a, const IN: usize, const OUT: usize, W = f32> {
    weight: &'a [W],
    /// One per row for int8, empty otherwise.
    scales: &'a [f32],
    bias: &'a [f32; OUT],
    kernel: Kernel,
}

impl<'a, const IN: usize, const OUT: usize, W: Storage> Linear<'a, IN, OUT, W> {
    /// The stored weights, [OUT, IN] row-major.
    pub fn weights(&self) -> &'a [W] {
        self.weight
    }

    /// The per-row scales (int8), or an empty slice.
    pub fn scales(&self) -> &'a [f32] {
        self.scales
    }

    pub fn bias(&self) -> &'a [f32; OUT] {
        self.bias
    }

    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }

    /// Output rows `start..start + y.len()` of `W·(head ‖ tail) + b` (for splitting a layer
    /// across threads). A range outside the layer or an input of the wrong length gives NaN.
    pub fn forward_rows(&self, head: &[f32], tail: &[f32], start: usize, y: &mut [f32]) {
        let end = start.saturating_add(y.len());
        if end > OUT || head.len() + tail.len() != IN {
            y.iter_mut().for_each(|v| *v = f32::NAN);
            return;
        }
        let rows = self.weight.get(start * IN..end * IN).unwrap_or(&[]);
        let scales = if W::SCALED {
            self.scales.get(start..end).unwrap_or(&[])
        } else {
            &[]
        };
        W::matvec(
            self.kernel,
            rows,
            scales,
            head,
            tail,
            &self.bias[start..end],
            y,
        );
    }
}

impl<'a, const IN: usize, const OUT: usize> Linear<'a, IN, OUT, F16> {
    /// f16 weights, [OUT, IN] row-major. Fails unless `weight` holds exactly OUT·IN values.
    pub fn new_f16(
        weight: &'a [F16],
        bias: &'a [f32; OUT],
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        if weight.len() != IN * OUT {
            return Err(length_error([OUT, IN], weight.len()));
        }
        Ok(Linear {
            weight,
            scales: &[],
            bias,
            kernel,
        })
    }
}

impl<'a, const IN: usize, const OUT: usize> Linear<'a, IN, OUT, i8> {
    /// int8 weights, [OUT, IN] row-major, row `j` standing for `scales[j]·weight[j, ..]`.
    pub fn new_i8(
        weight: &'a [i8],
        scales: &'a [f32; OUT],
        bias: &'a [f32; OUT],
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        if weight.len() != IN * OUT {
            return Err(length_error([OUT, IN], weight.len()));
        }
        Ok(Linear {
            weight,
            scales,
            bias,
            kernel,
        })
    }
}

impl<'a, const IN: usize, const OUT: usize> Linear<'a, IN, OUT> {
    /// `weight` is [OUT, IN] row-major (PyTorch layout). Fails unless it holds exactly OUT·IN values.
    pub fn new(
        weight: &'a [f32],
        bias: &'a [f32; OUT],
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        if weight.len() != IN * OUT {
            return Err(length_error([OUT, IN], weight.len()));
        }
        Ok(Linear {
            weight,
            scales: &[],
            bias,
            kernel,
        })
    }

    pub fn weight(&self) -> &'a [f32] {
        self.weight
    }
}

impl<const IN: usize, const OUT: usize, W: Storage> Layer<IN, OUT> for Linear<'_, IN, OUT, W> {
    fn forward_split(
        &self,
        head: &[f32],
        tail: &[f32],
        y: &mut [f32; OUT],
    ) -> Result<(), MlpError> {
        check_input_len(IN, head, tail)?;
        W::matvec(
            self.kernel,
            self.weight,
            self.scales,
            head,
            tail,
            self.bias,
            y,
        );
        Ok(())
    }

    fn warm(&self) {
        touch_cache_lines(self.weight);
        touch_cache_lines(self.scales);
        touch_cache_lines(self.bias);
    }
}

/// Reads one element per 64-byte line of `v` (the reads cannot be optimised away).
pub fn touch_cache_lines<T: Copy>(v: &[T]) {
    let step = (64 / core::mem::size_of::<T>().max(1)).max(1);
    for x in v.iter().step_by(step) {
        core::hint::black_box(*x);
    }
}

/// Per layer: the weight [OUT, IN] in storage `W`, for int8 then its row scales [OUT] (f32),
/// then the bias [OUT] (f32).
impl<'a, const IN: usize, const OUT: usize, W: Storage> Load<'a> for Linear<'a, IN, OUT, W> {
    fn load(
        src: &mut TensorCursor<'a, '_>,
        _hidden: Activation,
        kernel: Kernel,
    ) -> Result<Self, WeightError> {
        let weight = W::take(src, &[OUT, IN])?;
        let scales: &'a [f32] = if W::SCALED {
            src.take_f32(&[OUT])?
        } else {
            &[]
        };
        let bias = src.take_f32(&[OUT])?;
        let bias: &'a [f32; OUT] = bias.try_into().map_err(|_| WeightError::Truncated)?;
        if weight.len() != IN * OUT || (W::SCALED && scales.len() != OUT) {
            return Err(length_error([OUT, IN], weight.len()));
        }
        Ok(Linear {
            weight,
            scales,
            bias,
            kernel,
        })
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
            scales: &[],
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
    fn warm(&self) {
        self.layer.warm()
    }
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
    fn warm(&self) {
        self.layer.warm();
        self.rest.warm();
    }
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
pub type Mlp1<'a, const I: usize, const O: usize, W = f32> = Output<Linear<'a, I, O, W>>;
/// IN → H1 → OUT.
pub type Mlp2<'a, const I: usize, const H1: usize, const O: usize, W = f32> =
    Hidden<Linear<'a, I, H1, W>, Mlp1<'a, H1, O, W>, H1>;
/// IN → H1 → H2 → OUT.
pub type Mlp3<'a, const I: usize, const H1: usize, const H2: usize, const O: usize, W = f32> =
    Hidden<Linear<'a, I, H1, W>, Mlp2<'a, H1, H2, O, W>, H1>;
/// IN → H1 → H2 → H3 → OUT.
pub type Mlp4<
    'a,
    const I: usize,
    const H1: usize,
    const H2: usize,
    const H3: usize,
    const O: usize,
    W = f32,
> = Hidden<Linear<'a, I, H1, W>, Mlp3<'a, H1, H2, H3, O, W>, H1>;

/// The WTW adaptation module: history (2100) → 256 → 128 → latent (2), ELU.
pub type WtwAdaptation<'a, W = f32> = Mlp3<'a, 2100, 256, 128, 2, W>;
/// The WTW body: [history, latent] (2102) → 512 → 256 → 128 → actions (12), ELU.
pub type WtwBody<'a, W = f32> = Mlp4<'a, 2102, 512, 256, 128, 12, W>;
/// The WTW Go1 actuator network: [e_t, e_t−1, e_t−2, v_t, v_t−1, v_t−2] → 32 → 32 → τ, softsign.
pub type ActuatorNet<'a> = Mlp3<'a, 6, 32, 32, 1>;
