//! Times the core controller's `step` alone (same weights and inputs as `wtw-go1 run`), to split
//! the runner's in→out latency into policy time and HAL overhead.
//! `cargo run --release -p wtw-hal-go1 --example step_time -- BODY ADAPTATION [N]`

use std::time::Instant;
use wtw_core::controller::{Controller, ControllerOptions};
use wtw_core::mlp::Kernel;
use wtw_core::policy::WtwPolicy;
use wtw_core::types::{Command, SensorFrame};
use wtw_core::weights::owned::OwnedTensors;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let body = OwnedTensors::from_file(a[1].as_ref()).expect("body");
    let adaptation = OwnedTensors::from_file(a[2].as_ref()).expect("adaptation");
    let n: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let policy = WtwPolicy::load(
        &adaptation.source(),
        "adaptation.",
        &body.source(),
        "body.",
        Kernel::detect(),
    )
    .expect("policy");
    let mut c = Controller::<_, 30>::new(policy, wtw_core::GO1_WTW, ControllerOptions::default())
        .expect("controller");
    c.reset();
    let mut times = Vec::with_capacity(n);
    for k in 0..n {
        let frame = SensorFrame {
            timestamp_us: k as i64 * 20_000,
            ..SensorFrame::at_rest(wtw_core::GO1_WTW.default_pose_sdk())
        };
        let t = Instant::now();
        let out = c.step(&frame, &Command::IDLE_TROT);
        times.push(t.elapsed().as_secs_f64() * 1e6);
        std::hint::black_box(out);
    }
    times.sort_by(|x, y| x.total_cmp(y));
    let p = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
    println!(
        "{{\"steps\": {n}, \"step_us\": {{\"p50\": {:.1}, \"p99\": {:.1}, \"max\": {:.1}}}}}",
        p(0.5),
        p(0.99),
        times[n - 1]
    );
}
