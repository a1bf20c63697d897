//! The learner's dense layers: ELU MLPs over one flat parameter vector, with a hand-written
//! forward and backward pass on `gemm` (the matrix kernel candle used underneath). Why not an
//! autodiff library: a profile of the trainer put most of the learner's time in candle's
//! per-op allocations and single-threaded element-wise maps, not in the matrix products; three
//! small MLPs need only `Z = X·Wᵀ + b`, ELU and their derivatives. The candle version of the
//! same loss stays as the test reference (`ppo.rs`, `learner_matches_candle_autodiff`).
//!
//! Layout: weights `[out, in]` row-major then bias `[out]`, layer after layer — the core's
//! layout and the order of the checkpoint's tensors.

use crate::rng::SplitMix64;
use rayon::prelude::*;

/// Rows per parallel chunk of the element-wise passes.
const ROWS_PER_TASK: usize = 256;

/// `dst[m×n] (+)= lhs · rhs` with explicit strides (row stride, column stride) for each operand,
/// checked against the slices before the kernel runs. `accumulate` adds to `dst`.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    dst_rs: usize,
    lhs: &[f32],
    (lhs_rs, lhs_cs): (usize, usize),
    rhs: &[f32],
    (rhs_rs, rhs_cs): (usize, usize),
    accumulate: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rs: usize, cs: usize, rows: usize, cols: usize| {
        (rows.saturating_sub(1)) * rs + (cols.saturating_sub(1)) * cs
    };
    let fits = last(dst_rs, 1, m, n) < dst.len()
        && (k == 0 || last(lhs_rs, lhs_cs, m, k) < lhs.len())
        && (k == 0 || last(rhs_rs, rhs_cs, k, n) < rhs.len());
    assert!(fits, "matmul: operand shapes exceed their buffers");
    if k == 0 {
        if !accumulate {
            for r in 0..m {
                dst[r * dst_rs..r * dst_rs + n].fill(0.0);
            }
        }
        return;
    }
    // SAFETY: every index the kernel touches, (rows−1)·rs + (cols−1)·cs at most, was checked to
    // lie inside its slice above; `dst` is borrowed mutably, so it aliases neither input.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::Rayon(0),
        );
    }
}

/// A tensor's place in the flat parameter vector.
#[derive(Clone, Debug, PartialEq)]
pub struct Slot {
    pub offset: usize,
    pub dims: Vec<usize>,
}

impl Slot {
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.len()
    }
}

/// An ELU MLP whose parameters live in a flat vector (linear output layer).
#[derive(Clone, Debug)]
pub struct Mlp {
    pub sizes: Vec<usize>,
    /// (weight, bias) slot per layer.
    pub layers: Vec<(Slot, Slot)>,
}

/// Post-activation outputs of every layer of one forward pass (the last is the linear output).
#[derive(Clone, Debug, Default)]
pub struct Tape {
    pub outs: Vec<Vec<f32>>,
    pub rows: usize,
}

impl Tape {
    pub fn output(&self) -> &[f32] {
        self.outs.last().map(Vec::as_slice).unwrap_or(&[])
    }
}

/// ELU, branch-free so the element-wise pass vectorises: the learner's and the rollout's
/// forward passes spent ~5 % of all trainer CPU time in scalar `expf` calls (perf, `small.json`).
#[inline(always)]
fn elu(x: f32) -> f32 {
    let e = exp_nonpositive(x.min(0.0)) - 1.0;
    // NaN passes through (a diverged network must show in the losses, not read as 0).
    if x > 0.0 || x.is_nan() {
        x
    } else {
        e
    }
}

/// e^x for x ≤ 0 (x > 0 is not used), to within 2 ulp of `f32::exp` down to x = −87 (below
/// that e^x < 2⁻¹²⁵ and this returns about that: ELU's output is −1 either way). Cody–Waite
/// reduction x = n·ln2 + r with |r| ≤ ln2/2, a degree-7 Taylor polynomial for e^r, and 2ⁿ
/// built from its exponent bits; no branch, no call, no table.
#[inline(always)]
fn exp_nonpositive(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 1.5·2²³: adding and subtracting it rounds to the nearest integer (SSE2 has no round).
    const ROUND: f32 = 12_582_912.0;
    let x = x.max(-87.0);
    let n = (x * LOG2E + ROUND) - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // Horner from the highest term: 1/7!, 1/6!, … 1/1!, 1/0!.
    const TAYLOR: [f32; 8] = [
        1.0 / 5040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    let p = TAYLOR[1..].iter().fold(TAYLOR[0], |acc, &c| acc * r + c);
    // n ∈ [−126, 0]: 2ⁿ is a normal float with biased exponent n + 127.
    f32::from_bits(((n as i32 + 127) as u32) << 23) * p
}

/// ELU's derivative from its output: 1 above zero, e^z = y + 1 below.
fn elu_grad_from_output(y: f32) -> f32 {
    if y > 0.0 {
        1.0
    } else {
        y + 1.0
    }
}

impl Mlp {
    /// Appends the layers to `params`/`slots` with PyTorch's default initialisation
    /// (Kaiming-uniform: U(±1/√in) for weight and bias), drawn weight then bias per layer.
    pub fn new(
        sizes: &[usize],
        rng: &mut SplitMix64,
        params: &mut Vec<f32>,
        slots: &mut Vec<Slot>,
    ) -> Self {
        let mut layers = Vec::new();
        for w in sizes.windows(2) {
            let (i, o) = (w[0], w[1]);
            let bound = 1.0 / (i as f64).sqrt();
            let mut slot = |dims: Vec<usize>, params: &mut Vec<f32>| {
                let s = Slot {
                    offset: params.len(),
                    dims,
                };
                for _ in 0..s.len() {
                    params.push(((rng.uniform() * 2.0 - 1.0) * bound) as f32);
                }
                slots.push(s.clone());
                s
            };
            let weight = slot(vec![o, i], params);
            let bias = slot(vec![o], params);
            layers.push((weight, bias));
        }
        Mlp {
            sizes: sizes.to_vec(),
            layers,
        }
    }

    pub fn input_len(&self) -> usize {
        self.sizes.first().copied().unwrap_or(0)
    }
    pub fn output_len(&self) -> usize {
        self.sizes.last().copied().unwrap_or(0)
    }

    /// Forward pass of `rows` inputs `x` (`rows × input_len`) into `tape`.
    pub fn forward(&self, p: &[f32], x: &[f32], rows: usize, tape: &mut Tape) {
        tape.rows = rows;
        tape.outs.resize(self.layers.len(), Vec::new());
        let last = self.layers.len().saturating_sub(1);
        for (k, (w, b)) in self.layers.iter().enumerate() {
            let (o, i) = (w.dims[0], w.dims[1]);
            let (before, rest) = tape.outs.split_at_mut(k);
            let input: &[f32] = if k == 0 { x } else { &before[k - 1] };
            let out = &mut rest[0];
            out.resize(rows * o, 0.0);
            // Z = X·Wᵀ: Wᵀ[p][q] = W[q][p], so rhs row stride 1, column stride i.
            matmul(
                (rows, o, i),
                out,
                o,
                input,
                (i, 1),
                &p[w.range()],
                (1, i),
                false,
            );
            let bias = &p[b.range()];
            let hidden = k < last;
            out.par_chunks_mut(o * ROWS_PER_TASK).for_each(|chunk| {
                for row in chunk.chunks_mut(o) {
                    for (z, &bj) in row.iter_mut().zip(bias) {
                        *z += bj;
                        if hidden {
                            *z = elu(*z);
                        }
                    }
                }
            });
        }
    }

    /// Backward pass: `dout` (`rows × output_len`, consumed) is the loss gradient at the output;
    /// parameter gradients are *added* into `grads` (same layout as the parameters), and if
    /// `dx` is given, the gradient with respect to input columns `dx.1..dx.1 + width` is written
    /// to `dx.0` (`rows × width`).
    pub fn backward(
        &self,
        p: &[f32],
        x: &[f32],
        tape: &Tape,
        mut dout: Vec<f32>,
        grads: &mut [f32],
        dx: Option<(&mut [f32], usize)>,
    ) {
        let rows = tape.rows;
        let mut dx = dx;
        for k in (0..self.layers.len()).rev() {
            let (w, b) = &self.layers[k];
            let (o, i) = (w.dims[0], w.dims[1]);
            let input: &[f32] = if k == 0 { x } else { &tape.outs[k - 1] };
            // dW += dZᵀ·X: dZᵀ[q][r] = dZ[r][q] (row stride 1, column stride o).
            matmul(
                (o, i, rows),
                &mut grads[w.range()],
                i,
                &dout,
                (1, o),
                input,
                (i, 1),
                true,
            );
            let db = &mut grads[b.range()];
            for row in dout.chunks(o) {
                for (g, &d) in db.iter_mut().zip(row) {
                    *g += d;
                }
            }
            if k > 0 {
                // dH_{k−1} = dZ·W, then through the ELU of layer k−1.
                let mut dh = vec![0.0f32; rows * i];
                matmul(
                    (rows, i, o),
                    &mut dh,
                    i,
                    &dout,
                    (o, 1),
                    &p[w.range()],
                    (i, 1),
                    false,
                );
                let h = &tape.outs[k - 1];
                dh.par_chunks_mut(i * ROWS_PER_TASK)
                    .zip(h.par_chunks(i * ROWS_PER_TASK))
                    .for_each(|(d, y)| {
                        for (d, &y) in d.iter_mut().zip(y) {
                            *d *= elu_grad_from_output(y);
                        }
                    });
                dout = dh;
            } else if let Some((dst, col)) = dx.take() {
                let width = dst.len() / rows.max(1);
                // dX[:, col..col+width] = dZ·W[:, col..col+width].
                matmul(
                    (rows, width, o),
                    dst,
                    width,
                    &dout,
                    (o, 1),
                    &p[w.offset + col..w.offset + w.len()],
                    (i, 1),
                    false,
                );
            }
        }
    }
}

/// Adam (Kingma & Ba) on a flat parameter range, moments kept for checkpoints.
#[derive(Clone, Debug)]
pub struct Adam {
    pub m: Vec<f32>,
    pub v: Vec<f32>,
    pub t: u64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    /// Per-parameter learning-rate multipliers (`ppo.command_lr_gain`); empty = 1 for all.
    pub gains: Vec<f32>,
}

impl Adam {
    pub fn new(len: usize) -> Self {
        Adam {
            m: vec![0.0; len],
            v: vec![0.0; len],
            t: 0,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            gains: Vec::new(),
        }
    }

    /// One step of `params` (as long as the moments) on `grads × scale`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32], lr: f64, scale: f64) {
        self.t += 1;
        let c1 = (1.0 - self.beta1.powi(self.t as i32)) as f32;
        let c2 = (1.0 - self.beta2.powi(self.t as i32)) as f32;
        let (b1, b2, eps, lr, scale) = (
            self.beta1 as f32,
            self.beta2 as f32,
            self.eps as f32,
            lr as f32,
            scale as f32,
        );
        let gains = self.gains.iter().copied().chain(std::iter::repeat(1.0));
        for ((((p, &g), m), v), gain) in params
            .iter_mut()
            .zip(grads)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
            .zip(gains)
        {
            let g = g * scale;
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= gain * lr * ((*m / c1) / ((*v / c2).sqrt() + eps));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plain triple loops: the reference for the strided kernel calls.
    #[test]
    fn matmul_matches_loops_for_every_operand_layout() {
        let (m, n, k) = (5, 3, 4);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let reference: Vec<f32> = (0..m * n)
            .map(|e| (0..k).map(|p| a[(e / n) * k + p] * b[p * n + e % n]).sum())
            .collect();
        // Row-major A and B.
        let mut c = vec![0.0; m * n];
        matmul((m, n, k), &mut c, n, &a, (k, 1), &b, (n, 1), false);
        for (x, y) in c.iter().zip(&reference) {
            assert!((x - y).abs() < 1e-5);
        }
        // B given transposed (n × k row-major), read through strides; accumulate doubles.
        let bt: Vec<f32> = (0..n * k).map(|e| b[(e % k) * n + e / k]).collect();
        matmul((m, n, k), &mut c, n, &a, (k, 1), &bt, (1, k), true);
        for (x, y) in c.iter().zip(&reference) {
            assert!((x - 2.0 * y).abs() < 1e-5);
        }
    }

    /// The branch-free exp behind ELU agrees with `f32::exp` to 2 ulp over the range ELU
    /// feeds it, and ELU with it is ELU.
    #[test]
    fn fast_exp_matches_libm_on_nonpositive_inputs() {
        let mut worst = 0u32;
        let mut x = 0.0f32;
        while x > -87.0 {
            let (ours, libm) = (exp_nonpositive(x), x.exp());
            let ulps = (ours.to_bits() as i64 - libm.to_bits() as i64).unsigned_abs() as u32;
            worst = worst.max(ulps);
            x -= 0.000_37;
        }
        assert!(worst <= 2, "worst error {worst} ulp");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert!(exp_nonpositive(-200.0) < 1e-37 && exp_nonpositive(-200.0) >= 0.0);
        assert_eq!(elu(3.5), 3.5);
        assert_eq!(elu(0.0), 0.0);
        assert!((elu(-1.0) - ((-1.0f32).exp() - 1.0)).abs() < 1e-7);
        assert_eq!(elu(-1000.0), -1.0);
        assert!(elu(f32::NAN).is_nan());
    }

    #[test]
    #[should_panic(expected = "exceed")]
    fn matmul_refuses_operands_larger_than_their_buffers() {
        let mut c = vec![0.0; 4];
        matmul(
            (2, 2, 3),
            &mut c,
            2,
            &[0.0; 5],
            (3, 1),
            &[0.0; 6],
            (2, 1),
            false,
        );
    }

    /// Finite differences (f64 arithmetic on the f32 network) against the analytic backward.
    #[test]
    fn backward_matches_finite_differences() {
        let mut rng = SplitMix64::new(3);
        let (mut params, mut slots) = (Vec::new(), Vec::new());
        let mlp = Mlp::new(&[4, 6, 5, 2], &mut rng, &mut params, &mut slots);
        let rows = 3;
        let x: Vec<f32> = (0..rows * 4).map(|i| (i as f32 * 0.7).sin()).collect();
        // Loss = Σ c·y with fixed c, so dL/dy = c.
        let c: Vec<f32> = (0..rows * 2).map(|i| 0.5 - i as f32 * 0.2).collect();
        let loss = |p: &[f32]| {
            let mut t = Tape::default();
            mlp.forward(p, &x, rows, &mut t);
            t.output()
                .iter()
                .zip(&c)
                .map(|(&y, &c)| y as f64 * c as f64)
                .sum::<f64>()
        };
        let mut tape = Tape::default();
        mlp.forward(&params, &x, rows, &mut tape);
        let mut grads = vec![0.0f32; params.len()];
        let mut dx = vec![0.0f32; rows * 2];
        mlp.backward(
            &params,
            &x,
            &tape,
            c.clone(),
            &mut grads,
            Some((&mut dx, 1)),
        );
        for i in 0..params.len() {
            let h = 1e-2f32;
            let mut up = params.clone();
            up[i] += h;
            let mut down = params.clone();
            down[i] -= h;
            let fd = (loss(&up) - loss(&down)) / (2.0 * h as f64);
            assert!(
                (fd - grads[i] as f64).abs() < 2e-3,
                "param {i}: finite difference {fd}, backward {}",
                grads[i]
            );
        }
        // Input columns 1 and 2.
        for r in 0..rows {
            for (w, col) in [1usize, 2].iter().enumerate() {
                let h = 1e-2f32;
                let at = |d: f32| {
                    let mut xs = x.clone();
                    xs[r * 4 + col] += d;
                    let mut t = Tape::default();
                    mlp.forward(&params, &xs, rows, &mut t);
                    t.output()
                        .iter()
                        .zip(&c)
                        .map(|(&y, &c)| y as f64 * c as f64)
                        .sum::<f64>()
                };
                let fd = (at(h) - at(-h)) / (2.0 * h as f64);
                let got = dx[r * 2 + w] as f64;
                assert!((fd - got).abs() < 2e-3, "dx[{r},{col}]: {fd} vs {got}");
            }
        }
    }

    #[test]
    fn adam_first_step_moves_each_parameter_by_the_learning_rate() {
        // With bias correction, the first step is lr·g/(|g| + ε) ≈ lr·sign(g).
        let mut p = vec![1.0f32, -1.0, 0.5];
        let mut adam = Adam::new(3);
        adam.step(&mut p, &[2.0, -0.5, 0.0], 0.1, 1.0);
        assert!((p[0] - 0.9).abs() < 1e-6);
        assert!((p[1] + 0.9).abs() < 1e-6);
        assert_eq!(p[2], 0.5);
        assert_eq!(adam.t, 1);
    }
}
