//! Latency of one 50 Hz tick and its parts, single thread, batch 1.
//!
//! - `control_step/f32`: the whole `Controller::step` (frame, history, adaptation, body, targets);
//! - `control_step/f16`, `control_step/int8`: the same tick with the weights stored as f16 or
//!   int8 with per-row scales (quantised from the f32 files at load time);
//! - `control_step/f32_2threads`: f32, the first layer of each network split with a persistent
//!   worker thread (feature `threads`);
//! - `control_step/default`, `control_step/default_symmetrized`: the embedded default (the
//!   campaign's velocity-estimating 15-frame shape) as trained and mirror-symmetrized
//!   (`MaybeSymmetrized`, what a file marked `meta.inference` = 1 runs: two inferences and the
//!   mirrored history per tick). The default's file is marked, so `default_symmetrized` is the
//!   tick the runners fly;
//! - `adaptation/f32`, `body/f32`: each network alone on the standing history;
//! - `weight_stream_floor`: reading the same 7.3 MB of weights once (a vectorised sum), the
//!   memory floor of any implementation on this machine.
//!
//! Compare with a peer measured in the same run: `python3 scripts/peer_step.py` (see docs/core.md).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use wtw_benches::{standing_history, wtw_tensors};
use wtw_core::mlp::threads::Worker;
use wtw_core::mlp::{Kernel, Network};
use wtw_core::policy::{AnyShape, Policy, WtwPolicyF16, WtwPolicyI8};
use wtw_core::symmetry::{Inference, MaybeSymmetrized};
use wtw_core::{Command, Controller, ControllerOptions, SensorFrame, WtwPolicy, GO1_WTW};

/// Benchmarks `Controller::step` with `policy` as `control_step/<id>`.
fn bench_step<P: Policy>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: &str,
    policy: P,
) -> Controller<P, 30> {
    let mut ctl = Controller::<_, 30>::new(
        policy,
        GO1_WTW,
        ControllerOptions {
            stale_ticks: None,
            ..ControllerOptions::default()
        },
    )
    .unwrap();
    ctl.reset();
    let mut sensors = SensorFrame::at_rest(GO1_WTW.default_pose_sdk());
    let mut t = 0i64;
    g.bench_function(id, |bench| {
        bench.iter(|| {
            t += 20_000;
            sensors.timestamp_us = t;
            black_box(ctl.step(black_box(&sensors), black_box(&Command::IDLE_TROT)))
        })
    });
    ctl
}

fn benches(c: &mut Criterion) {
    let (a, b) = wtw_tensors();
    let policy = WtwPolicy::from_owned(&a, &b).unwrap();
    let history = standing_history();
    eprintln!("kernel: {:?}", Kernel::detect());
    let (a16, b16) = (a.to_f16(), b.to_f16());
    let (a8, b8) = (a.to_int8(), b.to_int8());
    eprintln!(
        "weights streamed per step: f16 {} bytes, int8 {} bytes",
        a16.data_bytes() + b16.data_bytes(),
        a8.data_bytes() + b8.data_bytes()
    );
    let worker = Worker::new().unwrap();

    let mut g = c.benchmark_group("control_step");
    let ctl = bench_step(&mut g, "f32", policy);
    bench_step(
        &mut g,
        "f16",
        WtwPolicyF16::from_quantized(&a16, &b16).unwrap(),
    );
    bench_step(
        &mut g,
        "int8",
        WtwPolicyI8::from_quantized(&a8, &b8).unwrap(),
    );
    bench_step(
        &mut g,
        "f32_2threads",
        WtwPolicy::from_owned(&a, &b)
            .unwrap()
            .split_first_layers(&worker),
    );
    let default =
        wtw_core::weights::owned::OwnedTensors::from_bytes(wtw_core::default_policy::wtwb())
            .unwrap();
    let shape = AnyShape::load_modules(&default.source(), &default.source()).unwrap();
    for (id, inference) in [
        ("default", Inference::AsTrained),
        ("default_symmetrized", Inference::Symmetrized),
    ] {
        let p = MaybeSymmetrized::<_, 2100>::new(shape, inference, &GO1_WTW);
        bench_step(&mut g, id, p);
    }
    g.finish();

    let policy = ctl.policy();
    let h: &[f32; 2100] = history.as_slice().try_into().unwrap();
    let mut latent = [0.0f32; 2];
    c.benchmark_group("adaptation")
        .bench_function("f32", |bench| {
            bench.iter(|| {
                policy
                    .adaptation
                    .forward(black_box(h), &mut latent)
                    .unwrap();
                black_box(latent)
            })
        });
    let mut actions = [0.0f32; 12];
    c.benchmark_group("body").bench_function("f32", |bench| {
        bench.iter(|| {
            policy
                .body
                .forward_split(black_box(h), black_box(&latent), &mut actions)
                .unwrap();
            black_box(actions)
        })
    });

    // The same bytes, read once each: every weight and bias tensor of both networks.
    let tensors: Vec<&[f32]> = a
        .tensors
        .iter()
        .chain(&b.tensors)
        .map(|t| t.data.as_slice())
        .collect();
    let bytes: usize = tensors.iter().map(|t| 4 * t.len()).sum();
    eprintln!("weights streamed per step: {bytes} bytes");
    let kernel = Kernel::detect();
    c.bench_function("weight_stream_floor", |bench| {
        bench.iter(|| {
            let s: f32 = tensors.iter().map(|t| kernel.sum(black_box(t))).sum();
            black_box(s)
        })
    });
}

criterion_group!(name = control; config = Criterion::default().sample_size(200); targets = benches);
criterion_main!(control);
