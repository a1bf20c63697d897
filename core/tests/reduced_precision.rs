//! f16 and int8 weight storage against f32: the 14 full-step reference cases, zero-copy blobs,
//! and a proptest that the error bounds hold on random histories in the training ranges. Every
//! error is also held to what an error model predicts for that input (`model_sigma`: the
//! number formats' rounding bounds propagated through the linearised network), not to a
//! multiple of what was once measured.
//! Error metric throughout: max over the 12 actions of |a − a_f32| / (1 + |a_f32|).

mod common;
use common::*;
use proptest::prelude::*;
use wtw_core::mlp::Kernel;
use wtw_core::policy::{Policy, PolicyOutput, WtwPolicy, WtwPolicyF16, WtwPolicyI8};
use wtw_core::weights::blob::Blob;
use wtw_core::weights::owned::QuantizedTensors;
use wtw_core::weights::{TensorSource, WeightError};
use wtw_core::GO1_WTW;

/// Goals of the work item (issue 6 item 3), which hold on inputs in the training ranges.
const F16_BOUND: f64 = 1e-3;
const I8_BOUND: f64 = 1e-2;
/// The reference cases whose histories lie in (or inside) the training ranges. The others are
/// N(0, σ²) noise in every observation, σ = 1, 3, 10, 100: far outside them (σ = 100 puts
/// joint velocities at 2000 rad/s); there quantisation error grows with the input scale.
const IN_RANGE: [&str; 4] = [
    "zeros",
    "standing_nominal_trot_clock",
    "random_uniform_seed20240618_0_pm1",
    "random_normal_seed20240618_1_scale0.1",
];

/// Unit roundoff of f32.
const U32: f64 = 1.0 / (1u64 << 24) as f64;

/// One layer for the error model: f32 weights `w` [out × in] (row-major) as f64, the
/// quantisation error bound `dw` per weight, the f32 bias (stored f32 in every format).
struct BoundLayer {
    out: usize,
    inp: usize,
    w: Vec<f64>,
    dw: Vec<f64>,
    b: Vec<f64>,
}

/// Per-weight bounds from the number formats, not from measurement: f16 round-to-nearest has
/// |Δw| ≤ 2⁻¹¹·|w| for normal values and ≤ 2⁻²⁵ (half the subnormal spacing) below 2⁻¹⁴; int8
/// with row scale s = max|row|/127 has |Δw| ≤ s/2 plus the f32 rounding of s·q. The test also
/// checks the quantiser's actual errors against these.
fn bound_layers(
    f32_tensors: &wtw_core::weights::owned::OwnedTensors,
    q: &QuantizedTensors,
    int8: bool,
) -> Vec<BoundLayer> {
    use wtw_core::weights::owned::OwnedData;
    let w32: Vec<_> = f32_tensors.tensors.iter().collect();
    let mut layers = Vec::new();
    let mut qi = 0;
    for pair in w32.chunks(2) {
        let (w, b) = (pair[0], pair[1]);
        let (out, inp) = (w.shape.dims[0], w.shape.dims[1]);
        let wq = &q.tensors[qi];
        let dw: Vec<f64> = if int8 {
            let scales = match &q.tensors[qi + 1].data {
                OwnedData::F32(s) => s.clone(),
                _ => panic!("int8 scales must be f32"),
            };
            let OwnedData::I8(qv) = &wq.data else {
                panic!("int8 weights")
            };
            let mut dw = vec![0.0; out * inp];
            for j in 0..out {
                let s = scales[j] as f64;
                let max_row = (0..inp)
                    .map(|i| (w.data[j * inp + i] as f64).abs())
                    .fold(0.0, f64::max);
                for i in 0..inp {
                    let bound = s / 2.0 + U32 * s * 127.0 + (max_row / 127.0 - s).abs() * 127.0;
                    let actual = (qv[j * inp + i] as f64 * s - w.data[j * inp + i] as f64).abs();
                    assert!(
                        actual <= bound,
                        "int8 quantiser beyond its bound: {actual} > {bound}"
                    );
                    dw[j * inp + i] = bound;
                }
            }
            qi += 3;
            dw
        } else {
            let OwnedData::F16(hv) = &wq.data else {
                panic!("f16 weights")
            };
            qi += 2;
            w.data
                .iter()
                .zip(hv)
                .map(|(&x, h)| {
                    let x = x as f64;
                    let bound = (x.abs() / 2048.0).max(1.0 / (1u64 << 25) as f64);
                    let actual = (h.to_f32() as f64 - x).abs();
                    assert!(
                        actual <= bound,
                        "f16 rounding beyond its bound: {actual} > {bound}"
                    );
                    bound
                })
                .collect()
        };
        layers.push(BoundLayer {
            out,
            inp,
            w: w.data.iter().map(|&v| v as f64).collect(),
            dw,
            b: b.data.iter().map(|&v| v as f64).collect(),
        });
    }
    layers
}

/// The error's standard deviation under the standard quantisation-noise model: each weight's
/// error independent and uniform in ±δ (variance δ²/3, δ the format bound of `bound_layers`),
/// propagated through the network linearised at the f32 activations (ELU' = 1 above 0, eʸ
/// below), errors of different inputs treated as independent. Plus the f32 dot-product
/// rounding of both computations under the same model (variance n·(u·|w·x|)²/3 per term).
fn propagate_sigma(layers: &[BoundLayer], x0: &[f64], v0: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut x, mut v) = (x0.to_vec(), v0.to_vec());
    for (l, layer) in layers.iter().enumerate() {
        let mut y = vec![0.0; layer.out];
        let mut vy = vec![0.0; layer.out];
        for j in 0..layer.out {
            let (mut acc, mut var, mut round) = (layer.b[j], 0.0, 0.0);
            for i in 0..layer.inp {
                let (w, dw) = (layer.w[j * layer.inp + i], layer.dw[j * layer.inp + i]);
                acc += w * x[i];
                var += dw * dw / 3.0 * x[i] * x[i] + w * w * v[i];
                round += (w * x[i]) * (w * x[i]);
            }
            y[j] = acc;
            vy[j] = var + 2.0 * layer.inp as f64 * U32 * U32 * round / 3.0;
        }
        if l + 1 < layers.len() {
            for j in 0..layer.out {
                let slope = if y[j] > 0.0 { 1.0 } else { y[j].exp() };
                vy[j] *= slope * slope;
                y[j] = if y[j] > 0.0 { y[j] } else { y[j].exp_m1() };
            }
        }
        x = y;
        v = vy;
    }
    (x, v)
}

/// σ of the relative action error (max over actions of σ_j / (1 + |a_j|)) under that model.
fn model_sigma(adaptation: &[BoundLayer], body: &[BoundLayer], h: &[f32], a32: &[f32; 12]) -> f64 {
    let x: Vec<f64> = h.iter().map(|&v| v as f64).collect();
    let (latent, v_latent) = propagate_sigma(adaptation, &x, &vec![0.0; x.len()]);
    let mut body_in = x.clone();
    body_in.extend(&latent);
    let mut v_in = vec![0.0; x.len()];
    v_in.extend(&v_latent);
    let (_, v) = propagate_sigma(body, &body_in, &v_in);
    v.iter()
        .zip(a32)
        .map(|(vj, &a)| vj.sqrt() / (1.0 + (a as f64).abs()))
        .fold(0.0, f64::max)
}

/// How many σ of the noise model an error may reach before the test calls it a defect. The
/// largest of 12 roughly Gaussian errors is typically 2σ; the int8 errors, whose rows share a
/// scale, reached 5σ on one of the 14 reference cases. A kernel or quantiser defect (a wrong
/// rounding mode, a lost scale, a misplaced row) moves errors by orders of magnitude.
const SIGMAS: f64 = 8.0;

fn rel(got: &[f32; 12], want: &[f32; 12]) -> f64 {
    got.iter()
        .zip(want)
        .map(|(&a, &b)| (a as f64 - b as f64).abs() / (1.0 + (b as f64).abs()))
        .fold(0.0, f64::max)
}

fn actions(p: &impl Policy, h: &[f32]) -> [f32; 12] {
    let mut out = PolicyOutput::default();
    p.infer(h, &mut out).unwrap();
    out.actions
}

fn reference_histories() -> Vec<(String, Vec<f32>, Vec<f64>)> {
    let cases = json("wtw-standin-body/reference_vectors_full_step.json");
    cases["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let h = floats(&c["obs_history"])
                .iter()
                .map(|&v| v as f32)
                .collect();
            (
                c["name"].as_str().unwrap().to_string(),
                h,
                floats(&c["actions_f64"]),
            )
        })
        .collect()
}

struct Models {
    a32: wtw_core::weights::owned::OwnedTensors,
    b32: wtw_core::weights::owned::OwnedTensors,
    a16: QuantizedTensors,
    b16: QuantizedTensors,
    a8: QuantizedTensors,
    b8: QuantizedTensors,
}

fn models() -> Models {
    let (a32, b32) = (adaptation(), standin_body());
    Models {
        a16: a32.to_f16(),
        b16: b32.to_f16(),
        a8: a32.to_int8(),
        b8: b32.to_int8(),
        a32,
        b32,
    }
}

#[test]
fn reference_cases_stay_within_the_bounds() {
    let m = models();
    let f32p = WtwPolicy::from_owned(&m.a32, &m.b32).unwrap();
    for kernel in [Kernel::Portable, Kernel::detect()] {
        let p16 = WtwPolicyF16::load(&m.a16.source(), "", &m.b16.source(), "", kernel).unwrap();
        let p8 = WtwPolicyI8::load(&m.a8.source(), "", &m.b8.source(), "", kernel).unwrap();
        let (mut w16, mut w8, mut w16_ref, mut w8_ref) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut in16, mut in8) = (0.0f64, 0.0f64);
        let (ad16, bo16) = (
            bound_layers(&m.a32, &m.a16, false),
            bound_layers(&m.b32, &m.b16, false),
        );
        let (ad8, bo8) = (
            bound_layers(&m.a32, &m.a8, true),
            bound_layers(&m.b32, &m.b8, true),
        );
        for (name, h, want) in reference_histories() {
            let a32 = actions(&f32p, &h);
            let a16 = actions(&p16, &h);
            let a8 = actions(&p8, &h);
            let e16 = rel(&a16, &a32);
            let e8 = rel(&a8, &a32);
            // Every case, in range or not, within SIGMAS of what the noise model predicts for it.
            let (s16, s8) = (
                model_sigma(&ad16, &bo16, &h, &a32),
                model_sigma(&ad8, &bo8, &h, &a32),
            );
            eprintln!(
                "{kernel:?} {name:40} f16 {e16:.2e} ({:.2} σ)  int8 {e8:.2e} ({:.2} σ)",
                e16 / s16,
                e8 / s8
            );
            assert!(
                e16 <= SIGMAS * s16,
                "{name}: f16 error {e16:e} beyond {SIGMAS} σ = {s16:e}"
            );
            assert!(
                e8 <= SIGMAS * s8,
                "{name}: int8 error {e8:e} beyond {SIGMAS} σ = {s8:e}"
            );
            w16 = w16.max(e16);
            w8 = w8.max(e8);
            if IN_RANGE.contains(&name.as_str()) {
                in16 = in16.max(e16);
                in8 = in8.max(e8);
            }
            w16_ref = w16_ref.max(rel_err(&a16, &want));
            w8_ref = w8_ref.max(rel_err(&a8, &want));
        }
        eprintln!(
            "{kernel:?}: max rel action error vs f32, all 14 cases: f16 {w16:.3e}, int8 {w8:.3e} \
             (vs the f64 reference: f16 {w16_ref:.3e}, int8 {w8_ref:.3e}); \
             the {} in-range cases: f16 {in16:.3e}, int8 {in8:.3e}",
            IN_RANGE.len()
        );
        assert!(in16 <= F16_BOUND, "f16 in range {in16:e}");
        assert!(in8 <= I8_BOUND, "int8 in range {in8:e}");
    }
}

#[test]
fn portable_and_simd_reduced_precision_kernels_agree() {
    let m = models();
    let (_, h, _) = reference_histories().swap_remove(9);
    for (q_a, q_b) in [(&m.a16, &m.b16), (&m.a8, &m.b8)] {
        let run = |k: Kernel| -> [f32; 12] {
            if matches!(
                q_a.tensors[0].data,
                wtw_core::weights::owned::OwnedData::F16(_)
            ) {
                actions(
                    &WtwPolicyF16::load(&q_a.source(), "", &q_b.source(), "", k).unwrap(),
                    &h,
                )
            } else {
                actions(
                    &WtwPolicyI8::load(&q_a.source(), "", &q_b.source(), "", k).unwrap(),
                    &h,
                )
            }
        };
        let e = rel(&run(Kernel::Portable), &run(Kernel::detect()));
        assert!(e <= 1e-5, "{e:e}");
    }
}

fn merged(a: &QuantizedTensors, b: &QuantizedTensors) -> Vec<u8> {
    let mut all = a.prefixed("adaptation.");
    all.extend(b.prefixed("body."));
    all.to_blob().unwrap()
}

fn aligned(bytes: &[u8]) -> Vec<u64> {
    let mut words = vec![0u64; bytes.len().div_ceil(8)];
    // SAFETY: u8 view of an owned u64 buffer, within its length.
    unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr() as *mut u8, bytes.len()) }
        .copy_from_slice(bytes);
    words
}

fn bytes_of(words: &[u64], len: usize) -> &[u8] {
    assert!(len <= 8 * words.len());
    // SAFETY: as above.
    unsafe { std::slice::from_raw_parts(words.as_ptr() as *const u8, len) }
}

#[test]
fn quantised_blobs_run_zero_copy_and_match_load_time_quantisation() {
    let m = models();
    let h = reference_histories().swap_remove(9).1;
    // f16: dtype 1; half the bytes of f32.
    let b16 = merged(&m.a16, &m.b16);
    let w16 = aligned(&b16);
    let blob = Blob::parse(bytes_of(&w16, b16.len())).unwrap();
    assert_eq!(blob.tensor_count(), 14);
    assert!(blob.tensor(0).is_none() && blob.tensor_any(0).is_some());
    let from_blob = WtwPolicyF16::from_blob(&blob).unwrap();
    let direct = WtwPolicyF16::from_quantized(&m.a16, &m.b16).unwrap();
    assert_eq!(actions(&from_blob, &h), actions(&direct, &h));
    // The weights are borrowed from the blob's bytes, not copied.
    let w = from_blob.body.layer.weights();
    let range = bytes_of(&w16, b16.len()).as_ptr_range();
    assert!(range.contains(&(w.as_ptr() as *const u8)));
    // int8: dtype 2, each weight followed by its scale tensor (7 layers → 21 tensors).
    let b8 = merged(&m.a8, &m.b8);
    let w8 = aligned(&b8);
    let blob = Blob::parse(bytes_of(&w8, b8.len())).unwrap();
    assert_eq!(blob.tensor_count(), 21);
    let from_blob = WtwPolicyI8::from_blob(&blob).unwrap();
    let direct = WtwPolicyI8::from_quantized(&m.a8, &m.b8).unwrap();
    assert_eq!(actions(&from_blob, &h), actions(&direct, &h));
    let f32_len = {
        let mut all = m.a32.prefixed("adaptation.");
        all.extend(m.b32.prefixed("body."));
        all.to_blob().unwrap().len()
    };
    eprintln!(
        "blob bytes: f32 {f32_len}, f16 {}, int8 {}",
        b16.len(),
        b8.len()
    );
    assert!(b16.len() < f32_len / 2 + 4096 && b8.len() < f32_len / 4 + 16384);
    // Copying back keeps dtypes; the f32-only reader refuses them.
    assert_eq!(QuantizedTensors::from_blob(&b8).unwrap(), {
        let mut all = m.a8.prefixed("adaptation.");
        all.extend(m.b8.prefixed("body."));
        all
    });
    assert!(matches!(
        wtw_core::weights::owned::OwnedTensors::from_blob(&b16),
        Err(WeightError::UnsupportedDtype { .. })
    ));
}

#[test]
fn wrong_storage_type_or_missing_scales_are_refused() {
    let m = models();
    // f32 tensors for an f16 policy, f16 for f32, int8 for f16.
    let r = WtwPolicyF16::load(&m.a32.source(), "", &m.b32.source(), "", Kernel::detect());
    assert!(
        matches!(r, Err(WeightError::UnsupportedDtype { index: 0 })),
        "{r:?}"
    );
    let r = WtwPolicy::load(&m.a16.source(), "", &m.b16.source(), "", Kernel::detect());
    assert!(
        matches!(r, Err(WeightError::UnsupportedDtype { index: 0 })),
        "{r:?}"
    );
    let r = WtwPolicyF16::load(&m.a8.source(), "", &m.b8.source(), "", Kernel::detect());
    assert!(
        matches!(r, Err(WeightError::UnsupportedDtype { index: 0 })),
        "{r:?}"
    );
    // int8 weights without their scales: the bias [256] is taken as the scales, then the
    // next weight matrix is found where the bias should be.
    let mut no_scales = m.a8.clone();
    no_scales.tensors.retain(|t| !t.name.ends_with("_scale"));
    let r = WtwPolicyI8::load(
        &no_scales.source(),
        "",
        &m.b8.source(),
        "",
        Kernel::detect(),
    );
    assert!(matches!(r, Err(WeightError::ShapeMismatch { .. })), "{r:?}");
    // A non-finite f16 weight.
    let mut inf = m.a16.clone();
    if let wtw_core::weights::owned::OwnedData::F16(d) = &mut inf.tensors[2].data {
        d[7] = wtw_core::mlp::F16(0x7c00);
    }
    let r = WtwPolicyF16::load(&inf.source(), "", &m.b16.source(), "", Kernel::detect());
    assert!(
        matches!(r, Err(WeightError::NonFinite { index: 2 })),
        "{r:?}"
    );
}

/// A 30-frame history in the training ranges, from a seed (xorshift).
fn random_history(seed: u64, tilt: f64) -> Vec<f32> {
    let mut s = seed | 1;
    let mut u = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let cfg = GO1_WTW;
    let mut h = Vec::with_capacity(2100);
    for _ in 0..30 {
        // Gravity: [0, 0, −1] tilted by up to `tilt` rad about a random horizontal axis.
        let (t, phi) = (tilt * u(), std::f64::consts::TAU * u());
        let g = [t.sin() * phi.cos(), t.sin() * phi.sin(), -t.cos()];
        h.extend(g.iter().map(|&v| v as f32));
        for i in 0..15 {
            let (lo, hi) = (cfg.command_min[i] as f64, cfg.command_max[i] as f64);
            h.push(((lo + (hi - lo) * u()) * cfg.command_scales[i] as f64) as f32);
        }
        h.extend((0..12).map(|_| (u() - 0.5) as f32)); // joint offsets ±0.5 rad
        h.extend((0..12).map(|_| ((u() * 20.0 - 10.0) * cfg.dof_vel_scale as f64) as f32));
        h.extend((0..24).map(|_| (u() * 6.0 - 3.0) as f32)); // actions, last actions ±3
        h.extend((0..4).map(|_| (u() * 2.0 - 1.0) as f32)); // clock
    }
    h
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    #[test]
    fn error_bounds_hold_on_random_histories_in_the_training_ranges(seed in any::<u64>(), tilt in 0.0f64..0.5) {
        use std::sync::OnceLock;
        static M: OnceLock<Models> = OnceLock::new();
        static WORST: std::sync::Mutex<(f64, f64)> = std::sync::Mutex::new((0.0, 0.0));
        let m = M.get_or_init(models);
        let f32p = WtwPolicy::from_owned(&m.a32, &m.b32).unwrap();
        let p16 = WtwPolicyF16::from_quantized(&m.a16, &m.b16).unwrap();
        let p8 = WtwPolicyI8::from_quantized(&m.a8, &m.b8).unwrap();
        let h = random_history(seed, tilt);
        let a32 = actions(&f32p, &h);
        let e16 = rel(&actions(&p16, &h), &a32);
        let e8 = rel(&actions(&p8, &h), &a32);
        static LAYERS: OnceLock<[Vec<BoundLayer>; 4]> = OnceLock::new();
        let [ad16, bo16, ad8, bo8] = LAYERS.get_or_init(|| [
            bound_layers(&m.a32, &m.a16, false),
            bound_layers(&m.b32, &m.b16, false),
            bound_layers(&m.a32, &m.a8, true),
            bound_layers(&m.b32, &m.b8, true),
        ]);
        let (s16, s8) = (model_sigma(ad16, bo16, &h, &a32), model_sigma(ad8, bo8, &h, &a32));
        prop_assert!(e16 <= SIGMAS * s16, "f16 {e16:e} beyond {SIGMAS} σ = {s16:e}");
        prop_assert!(e8 <= SIGMAS * s8, "int8 {e8:e} beyond {SIGMAS} σ = {s8:e}");
        {
            let mut w = WORST.lock().unwrap();
            let first = w.0 == 0.0;
            *w = (w.0.max(e16), w.1.max(e8));
            if first || e16 >= w.0 || e8 >= w.1 {
                eprintln!("random histories: worst so far f16 {:.3e}, int8 {:.3e}", w.0, w.1);
            }
        }
        prop_assert!(e16 <= F16_BOUND, "f16 {e16:e}");
        prop_assert!(e8 <= I8_BOUND, "int8 {e8:e}");
    }
}
