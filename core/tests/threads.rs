//! Feature `threads`: the first layer split across a persistent worker gives exactly the
//! single-thread results (same kernel, same rows, same summation order).

mod common;
use common::*;
use wtw_core::mlp::threads::Worker;
use wtw_core::policy::{Policy, PolicyOutput, WtwPolicy, WtwPolicyI8};

fn histories() -> Vec<Vec<f32>> {
    json("wtw-standin-body/reference_vectors_full_step.json")["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            floats(&c["obs_history"])
                .iter()
                .map(|&v| v as f32)
                .collect()
        })
        .collect()
}

fn run(p: &impl Policy, h: &[f32]) -> PolicyOutput {
    let mut out = PolicyOutput::default();
    p.infer(h, &mut out).unwrap();
    out
}

#[test]
fn split_first_layers_match_single_thread_bit_for_bit() {
    let (a, b) = (adaptation(), standin_body());
    let worker = Worker::new().unwrap();
    let one = WtwPolicy::from_owned(&a, &b).unwrap();
    let two = WtwPolicy::from_owned(&a, &b)
        .unwrap()
        .split_first_layers(&worker);
    let (a8, b8) = (a.to_int8(), b.to_int8());
    let one8 = WtwPolicyI8::from_quantized(&a8, &b8).unwrap();
    let two8 = WtwPolicyI8::from_quantized(&a8, &b8)
        .unwrap()
        .split_first_layers(&worker);
    for _ in 0..50 {
        for h in histories() {
            assert_eq!(run(&one, &h), run(&two, &h));
            assert_eq!(run(&one8, &h), run(&two8, &h));
        }
    }
    // A short history is still an error, not a hang or a panic.
    let mut out = PolicyOutput::default();
    assert!(two.infer(&[0.0; 10], &mut out).is_err());
}

#[test]
fn a_worker_shared_by_two_threads_still_gives_the_same_results() {
    let (a, b) = (adaptation(), standin_body());
    let worker = Worker::new().unwrap();
    let one = WtwPolicy::from_owned(&a, &b).unwrap();
    let two = WtwPolicy::from_owned(&a, &b)
        .unwrap()
        .split_first_layers(&worker);
    let hs = histories();
    let want: Vec<_> = hs.iter().map(|h| run(&one, h)).collect();
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                for _ in 0..30 {
                    for (h, w) in hs.iter().zip(&want) {
                        assert_eq!(&run(&two, h), w);
                    }
                }
            });
        }
    });
}

#[test]
fn the_worker_parks_when_idle_and_wakes_for_the_next_tick() {
    let (a, b) = (adaptation(), standin_body());
    let worker = Worker::new().unwrap();
    let one = WtwPolicy::from_owned(&a, &b).unwrap();
    let two = WtwPolicy::from_owned(&a, &b)
        .unwrap()
        .split_first_layers(&worker);
    let h = &histories()[9];
    for _ in 0..5 {
        std::thread::sleep(wtw_core::mlp::threads::SPIN * 5);
        assert_eq!(run(&one, h), run(&two, h));
    }
    let _ = two; // the split policy borrows the worker: done with it first
    drop(worker); // joins the thread
}
