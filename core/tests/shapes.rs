//! Every policy shape the trainer exports loads through `AnyShape` (what the C ABI, the firmware
//! example, `wtw-go1` and `wtw-sim` all call) and runs on the newest frames of the 30-frame
//! history. The networks are checked against a plain f64 MLP written here, not the core's kernels.

use wtw_core::policy::{
    AnyShape, Policy, PolicyOutput, LATENT_WITH_VELOCITY, SMALL15_FRAMES, SMALL_FRAMES,
};
use wtw_core::weights::blob::Blob;
use wtw_core::weights::owned::{OwnedTensor, OwnedTensors};
use wtw_core::weights::Shape;

const FRAME: usize = 70;

/// Deterministic weights in ±scale (a 64-bit LCG; no rand dependency in the core's tests).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self, scale: f32) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
    }
}

/// An ELU MLP's tensors `prefix{2i}.weight [out, in]`, `prefix{2i}.bias [out]`.
fn mlp(prefix: &str, sizes: &[usize], rng: &mut Lcg) -> OwnedTensors {
    let mut t = OwnedTensors::default();
    for (l, w) in sizes.windows(2).enumerate() {
        let (inp, out) = (w[0], w[1]);
        let scale = 1.0 / (inp as f32).sqrt();
        t.tensors.push(OwnedTensor {
            name: format!("{prefix}{}.weight", 2 * l),
            shape: Shape::new(&[out, inp]).unwrap(),
            data: (0..out * inp).map(|_| rng.next(scale)).collect(),
        });
        t.tensors.push(OwnedTensor {
            name: format!("{prefix}{}.bias", 2 * l),
            shape: Shape::new(&[out]).unwrap(),
            data: (0..out).map(|_| rng.next(0.1)).collect(),
        });
    }
    t
}

/// The reference: the same MLP in f64 loops.
fn mlp_f64(t: &OwnedTensors, prefix: &str, input: &[f64]) -> Vec<f64> {
    let layers: Vec<&OwnedTensor> = t
        .tensors
        .iter()
        .filter(|x| x.name.starts_with(prefix))
        .collect();
    let mut x = input.to_vec();
    for (l, pair) in layers.chunks(2).enumerate() {
        let (w, b) = (pair[0], pair[1]);
        let (out, inp) = (w.shape.dims[0], w.shape.dims[1]);
        assert_eq!(inp, x.len());
        let mut y: Vec<f64> = (0..out)
            .map(|j| {
                b.data[j] as f64
                    + (0..inp)
                        .map(|i| w.data[j * inp + i] as f64 * x[i])
                        .sum::<f64>()
            })
            .collect();
        if l + 1 < layers.len() / 2 {
            for v in &mut y {
                if *v < 0.0 {
                    *v = v.exp_m1();
                }
            }
        }
        x = y;
    }
    x
}

/// A trainer-style blob: `adaptation.*` and `body.*` in one file, `frames` of history, a
/// latent of `latent` values.
fn trained_blob(frames: usize, latent: usize, seed: u64) -> OwnedTensors {
    let mut rng = Lcg(seed);
    let hist = frames * FRAME;
    let mut t = mlp("adaptation.", &[hist, 64, 32, latent], &mut rng);
    t.extend(mlp("body.", &[hist + latent, 128, 128, 64, 12], &mut rng));
    t
}

fn history(seed: u64) -> Vec<f32> {
    let mut rng = Lcg(seed);
    (0..30 * FRAME).map(|_| rng.next(1.5)).collect()
}

fn check_shape(frames: usize, latent: usize) {
    let tensors = trained_blob(frames, latent, 7 + frames as u64);
    // Through the blob bytes, as the C ABI and the firmware read it (in place, no copy).
    let bytes = tensors.to_blob().unwrap();
    let blob = Blob::parse(&bytes).unwrap();
    let policy = AnyShape::load_modules(&blob, &blob).unwrap();
    assert_eq!(policy.frames(), frames);
    match (frames, latent, &policy) {
        (SMALL_FRAMES, 2, AnyShape::Small(_))
        | (SMALL15_FRAMES, 2, AnyShape::Small15(_))
        | (SMALL15_FRAMES, LATENT_WITH_VELOCITY, AnyShape::Small15Vel(_)) => {}
        _ => panic!("{frames} frames, latent {latent} loaded as {policy:?}"),
    }
    assert_eq!(policy.estimates_velocity(), latent == LATENT_WITH_VELOCITY);

    let h = history(frames as u64);
    let mut out = PolicyOutput::default();
    policy.infer(&h, &mut out).unwrap();
    assert_eq!(out.latent().len(), latent);
    match out.velocity_estimate() {
        Some(v) => {
            assert_eq!(latent, LATENT_WITH_VELOCITY);
            for k in 0..3 {
                assert_eq!(
                    v[k],
                    out.latent()[2 + k] / wtw_core::policy::BODY_VELOCITY_SCALE
                );
            }
        }
        None => assert_ne!(latent, LATENT_WITH_VELOCITY),
    }

    // Reference: the newest `frames` frames (the tail of the oldest-first window).
    let newest: Vec<f64> = h[(30 - frames) * FRAME..]
        .iter()
        .map(|&v| v as f64)
        .collect();
    let latent = mlp_f64(&tensors, "adaptation.", &newest);
    let mut body_in = newest.clone();
    body_in.extend(&latent);
    let actions = mlp_f64(&tensors, "body.", &body_in);
    for (i, (&got, &want)) in out.latent().iter().zip(&latent).enumerate() {
        assert!(
            (got as f64 - want).abs() <= 1e-4 * (1.0 + want.abs()),
            "latent[{i}] {got} vs {want}"
        );
    }
    for (i, (&got, &want)) in out.actions.iter().zip(&actions).enumerate() {
        assert!(
            (got as f64 - want).abs() <= 1e-4 * (1.0 + want.abs()),
            "action[{i}] {got} vs {want}"
        );
    }
    // The oldest frames it does not read must not change the output.
    let mut older = h.clone();
    for v in &mut older[..(30 - frames) * FRAME] {
        *v = 1e3;
    }
    let mut out2 = PolicyOutput::default();
    policy.infer(&older, &mut out2).unwrap();
    assert_eq!(out.actions, out2.actions);
}

#[test]
fn five_frame_exports_load_and_read_the_newest_frames() {
    check_shape(SMALL_FRAMES, 2);
}

#[test]
fn fifteen_frame_exports_load_and_read_the_newest_frames() {
    check_shape(SMALL15_FRAMES, 2);
}

#[test]
fn fifteen_frame_exports_with_a_velocity_estimate_load_and_read_the_newest_frames() {
    check_shape(SMALL15_FRAMES, LATENT_WITH_VELOCITY);
}

#[test]
fn a_shape_the_core_has_no_type_for_is_refused_with_each_reason() {
    // 10 frames: the trainer can train it, the core has no fixed-size type for it.
    let bytes = trained_blob(10, 2, 3).to_blob().unwrap();
    let blob = Blob::parse(&bytes).unwrap();
    let err = AnyShape::load_modules(&blob, &blob).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("WTW shape")
            && text.contains("5-frame")
            && text.contains("15-frame")
            && text.contains("velocity estimate"),
        "{text}"
    );
    // The history length is what fails, for every shape.
    for e in [err.wtw, err.small, err.small15, err.small15_velocity] {
        assert!(
            matches!(e, wtw_core::weights::WeightError::ShapeMismatch { .. }),
            "{e:?}"
        );
    }
}
