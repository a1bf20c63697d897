//! A fake bridge for timing `wtw-go1 run` on loopback: publishes the bridge's three state channels
//! at 500 Hz (bridge order), presses R2 twice (calibrate, start), and for every
//! `pd_plustau_targets` received computes the time since the publish of the latest
//! `leg_control_data` (the datagram that triggers the runner's tick), on this process's clock.
//!
//! `cargo run --release -p wtw-hal-go1 --example loopback_peer -- SECONDS [URL]`; prints one JSON
//! line. Run it and the runner in one private network namespace (docs/hal-go1.md).

use std::time::{Duration, Instant};
use wtw_hal_go1::lcm::transport::Lcm;
use wtw_hal_go1::lcm::url::UdpmUrl;
use wtw_hal_go1::lcm::*;

fn pct(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v[(((v.len() - 1) as f64) * p / 100.0).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let url = UdpmUrl::parse(
        args.get(2)
            .map(String::as_str)
            .unwrap_or("udpm://239.255.76.67:7667?ttl=0"),
    )
    .expect("url");
    let mut publisher = Lcm::new(url).expect("publisher");
    let mut listener = Lcm::new(url).expect("listener");
    listener.set_channel_filter(Some(&["pd_plustau_targets"]));
    listener.subscribe().expect("subscribe");
    let default_q = [
        -0.1f32, 0.8, -1.5, 0.1, 0.8, -1.5, -0.1, 1.0, -1.5, 0.1, 1.0, -1.5,
    ];
    let mut leg = LegControlData {
        q: default_q,
        ..Default::default()
    };
    let imu = StateEstimator {
        quat: [1.0, 0.0, 0.0, 0.0],
        aBody: [0.0, 0.0, 9.81],
        contact_estimate: [290.0, 300.0, 330.0, 320.0],
        ..Default::default()
    };
    let start = Instant::now();
    let running_after = Duration::from_millis(2500);
    let mut latencies_us: Vec<f64> = Vec::new();
    let mut intervals_us: Vec<f64> = Vec::new();
    let mut last_pd: Option<Instant> = None;

    let mut k: u64 = 0;
    while start.elapsed().as_secs_f64() < seconds {
        let t = start.elapsed();
        let mut rc = RcCommand::default();
        for press in [Duration::from_millis(1000), Duration::from_millis(2000)] {
            if t >= press && t < press + Duration::from_millis(60) {
                rc.right_lower_right_switch = 1;
            }
        }
        // Small motion so the state is not frozen (q varies by 1 mrad).
        leg.q[1] = default_q[1] + 0.001 * ((k % 100) as f32 / 100.0);
        publisher
            .publish_message("state_estimator_data", &imu)
            .expect("publish");
        publisher
            .publish_message("leg_control_data", &leg)
            .expect("publish");
        let last_leg = Instant::now();
        publisher
            .publish_message("rc_command", &rc)
            .expect("publish");
        k += 1;
        let next = start + Duration::from_micros(2000 * k);
        while let Some(m) = listener.recv_until(Some(next)).expect("recv") {
            let at = m.received_at;
            if at - start >= running_after {
                latencies_us.push((at - last_leg).as_secs_f64() * 1e6);
                if let Some(p) = last_pd {
                    intervals_us.push((at - p).as_secs_f64() * 1e6);
                }
                last_pd = Some(at);
            }
        }
    }
    let n = latencies_us.len();
    let mean_i = intervals_us.iter().sum::<f64>() / intervals_us.len().max(1) as f64;
    let std_i = (intervals_us
        .iter()
        .map(|x| (x - mean_i).powi(2))
        .sum::<f64>()
        / intervals_us.len().max(1) as f64)
        .sqrt();
    latencies_us.sort_by(|a, b| a.total_cmp(b));
    println!(
        "{{\"targets\": {n}, \"state_msgs\": {}, \"latency_us\": {{\"p50\": {:.1}, \"p99\": {:.1}, \"max\": {:.1}}}, \"cmd_period_us\": {{\"mean\": {:.1}, \"std\": {:.1}}}}}",
        k,
        pct(&latencies_us, 50.0),
        pct(&latencies_us, 99.0),
        latencies_us.last().copied().unwrap_or(f64::NAN),
        mean_i,
        std_i
    );
}
