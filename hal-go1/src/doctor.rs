//! `wtw-go1 doctor`: checks what most often breaks LCM deployments and prints a verdict per check.

use clap::ArgMatches;
use std::collections::{BTreeMap, VecDeque};
use std::net::Ipv4Addr;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use wtw_hal_go1::lcm::datagram::SELF_TEST_CHANNEL;
use wtw_hal_go1::lcm::messages::channel;
use wtw_hal_go1::lcm::transport::{Lcm, DEFAULT_RECV_BUF_SIZE};
use wtw_hal_go1::lcm::{LegControlData, RcCommand, StateEstimator};

#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Verdict {
    Pass,
    Info,
    Warn,
    Fail,
}

struct Report {
    worst: Verdict,
}

impl Report {
    fn say(&mut self, v: Verdict, check: &str, detail: &str) {
        let tag = match v {
            Verdict::Pass => "PASS",
            Verdict::Info => "INFO",
            Verdict::Warn => "WARN",
            Verdict::Fail => "FAIL",
        };
        println!("[{tag}] {check}: {detail}");
        if v > self.worst {
            self.worst = v;
        }
    }
}

/// Routes from /proc/net/route as (interface, destination, mask).
fn ipv4_routes() -> Vec<(String, Ipv4Addr, Ipv4Addr)> {
    let Ok(text) = std::fs::read_to_string("/proc/net/route") else {
        return Vec::new();
    };
    let parse = |h: &str| {
        u32::from_str_radix(h, 16)
            .ok()
            .map(|x| Ipv4Addr::from(x.swap_bytes()))
    };
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            Some((f.first()?.to_string(), parse(f.get(1)?)?, parse(f.get(7)?)?))
        })
        .collect()
}

fn route_for(group: Ipv4Addr) -> Option<(String, Ipv4Addr, Ipv4Addr)> {
    ipv4_routes()
        .into_iter()
        .filter(|(_, dst, mask)| u32::from(group) & u32::from(*mask) == u32::from(*dst))
        .max_by_key(|(_, _, mask)| u32::from(*mask).count_ones())
}

#[derive(Default)]
struct ChannelStats {
    count: u64,
    undecodable: u64,
    first: Option<Instant>,
    last: Option<Instant>,
    intervals_us: Vec<f64>,
}

pub fn doctor(a: &ArgMatches) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let mut r = Report {
        worst: Verdict::Pass,
    };
    let url = crate::url_of(a)?;
    let seconds = a
        .get_one::<f64>("seconds")
        .copied()
        .unwrap_or(2.0)
        .clamp(0.1, 600.0);
    r.say(Verdict::Info, "url", &format!("{url}"));
    if url.ttl == 0 {
        r.say(Verdict::Info, "ttl", "ttl=0: traffic stays on this host (fine beside lcm_position on the Go1; a runner on another host needs ttl>=1 on BOTH ends, and the stock bridge uses ttl=0 unless LCM_DEFAULT_URL is set for it)");
    } else {
        r.say(
            Verdict::Pass,
            "ttl",
            &format!(
                "ttl={} (the bridge must also use ttl>=1 if it is on another host)",
                url.ttl
            ),
        );
    }

    // 1. Multicast route.
    match route_for(url.group) {
        Some((iface, dst, mask)) => r.say(
            Verdict::Pass,
            "multicast route",
            &format!("{} goes out {iface} (route {dst}/{})", url.group, u32::from(mask).count_ones()),
        ),
        None => r.say(
            Verdict::Fail,
            "multicast route",
            &format!(
                "no route covers {}; LCM cannot publish. Fix (same host only): sudo ip route add 224.0.0.0/4 dev lo   \
                 (to reach another host: sudo ip route add 224.0.0.0/4 dev <interface to the robot, e.g. eth0>)",
                url.group
            ),
        ),
    }

    // 2. Receive buffer.
    if let Some(max) = std::fs::read_to_string("/proc/sys/net/core/rmem_max")
        .ok()
        .and_then(|s| s.trim().parse::<usize>().ok())
    {
        if max < DEFAULT_RECV_BUF_SIZE {
            r.say(Verdict::Warn, "receive buffer", &format!(
                "net.core.rmem_max = {max} < {DEFAULT_RECV_BUF_SIZE}: camera bursts can push out bridge state. Fix: sudo sysctl -w net.core.rmem_max={DEFAULT_RECV_BUF_SIZE}"));
        } else {
            r.say(
                Verdict::Pass,
                "receive buffer",
                &format!("net.core.rmem_max = {max}"),
            );
        }
    }

    // 2b. Real-time scheduling, as `run --rt-priority` asks for it.
    match wtw_rt::would_grant(1) {
        Ok(()) => r.say(
            Verdict::Pass,
            "real-time",
            "SCHED_FIFO permitted: fly with `wtw-go1 run --rt-priority 50`",
        ),
        Err(e) => r.say(
            Verdict::Warn,
            "real-time",
            &format!("{e}: `run --rt-priority` will refuse, and the loop as an ordinary thread can be delayed by other work on its cores"),
        ),
    }

    // 3. Self-test round trip (what liblcm does when it first subscribes).
    let mut lcm = Lcm::new(url)?;
    if let Err(e) = lcm.subscribe() {
        r.say(
            Verdict::Fail,
            "subscribe",
            &format!("cannot bind port {} / join {}: {e}", url.port, url.group),
        );
        return Ok(ExitCode::FAILURE);
    }
    lcm.set_deliver_self_test(true);
    match lcm.publish_self_test() {
        Err(e) => r.say(
            Verdict::Fail,
            "self-test",
            &format!(
                "cannot send to {}:{}: {e} (no multicast route? see above)",
                url.group, url.port
            ),
        ),
        Ok(()) => {
            let deadline = Instant::now() + Duration::from_millis(500);
            let mut ok = false;
            while let Some(m) = lcm.recv_until(Some(deadline))? {
                if m.channel == SELF_TEST_CHANNEL {
                    ok = true;
                    break;
                }
            }
            if ok {
                r.say(
                    Verdict::Pass,
                    "self-test",
                    "our own LCM_SELF_TEST datagram came back over multicast loopback",
                );
            } else {
                r.say(Verdict::Fail, "self-test", "sent LCM_SELF_TEST but it never came back within 0.5 s (firewall dropping multicast, or multicast loopback off on this route)");
            }
        }
    }
    lcm.set_deliver_self_test(false);

    // 4. Listen.
    println!("listening {seconds:.1} s ...");
    let mut stats: BTreeMap<String, ChannelStats> = BTreeMap::new();
    let mut legs: VecDeque<LegControlData> = VecDeque::new();
    let mut imus: VecDeque<StateEstimator> = VecDeque::new();
    let mut rcs: VecDeque<RcCommand> = VecDeque::new();
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    while let Some(m) = lcm.recv_until(Some(end))? {
        let s = stats.entry(m.channel.to_string()).or_default();
        if let Some(last) = s.last {
            s.intervals_us
                .push((m.received_at - last).as_secs_f64() * 1e6);
        }
        s.first.get_or_insert(m.received_at);
        s.last = Some(m.received_at);
        s.count += 1;
        let ok = match m.channel {
            channel::LEG_CONTROL_DATA => LegControlData::decode(m.payload)
                .map(|x| legs.push_back(x))
                .is_ok(),
            channel::STATE_ESTIMATOR_DATA => StateEstimator::decode(m.payload)
                .map(|x| imus.push_back(x))
                .is_ok(),
            channel::RC_COMMAND => RcCommand::decode(m.payload)
                .map(|x| rcs.push_back(x))
                .is_ok(),
            channel::PD_PLUSTAU_TARGETS => {
                wtw_hal_go1::lcm::PdTauTargets::decode(m.payload).is_ok()
            }
            _ => true,
        };
        if !ok {
            s.undecodable += 1;
        }
        // Bounded memory: keep at most 10 s of 500 Hz samples.
        if legs.len() > 5000 {
            legs.pop_front();
        }
        if imus.len() > 5000 {
            imus.pop_front();
        }
        if rcs.len() > 5000 {
            rcs.pop_front();
        }
    }
    for ch in [
        channel::STATE_ESTIMATOR_DATA,
        channel::LEG_CONTROL_DATA,
        channel::RC_COMMAND,
    ] {
        match stats.get(ch) {
            None => r.say(Verdict::Fail, ch, "nothing received: is lcm_position running (and answered its Enter prompt)? On another host: ttl>=1 on both ends and a multicast route"),
            Some(s) => {
                let rate = s.count as f64 / seconds;
                let (mean, std, max) = spread(&s.intervals_us);
                let detail = format!("{:.1} Hz, interval mean {:.0} µs, jitter std {:.0} µs, max gap {:.1} ms", rate, mean, std, max / 1000.0);
                if s.undecodable > 0 {
                    r.say(Verdict::Fail, ch, &format!("{} of {} messages do not decode (wrong type/fingerprint: a different lcm_types version?) — {detail}", s.undecodable, s.count));
                } else if (400.0..=600.0).contains(&rate) && max < 20_000.0 {
                    r.say(Verdict::Pass, ch, &detail);
                } else {
                    r.say(Verdict::Warn, ch, &format!("expected ~500 Hz from the bridge with no gaps over 20 ms — {detail}"));
                }
            }
        }
    }
    if let Some(s) = stats.get(channel::PD_PLUSTAU_TARGETS) {
        r.say(
            Verdict::Warn,
            channel::PD_PLUSTAU_TARGETS,
            &format!(
                "{:.1} Hz: another controller is already publishing targets; run only one",
                s.count as f64 / seconds
            ),
        );
    }
    let others: Vec<String> = stats
        .iter()
        .filter(|(c, _)| {
            ![
                channel::STATE_ESTIMATOR_DATA,
                channel::LEG_CONTROL_DATA,
                channel::RC_COMMAND,
                channel::PD_PLUSTAU_TARGETS,
            ]
            .contains(&c.as_str())
        })
        .map(|(c, s)| format!("{c} ({})", s.count))
        .collect();
    if !others.is_empty() {
        r.say(Verdict::Info, "other channels", &others.join(", "));
    }
    let frag = lcm.reassembly_stats();
    if frag.timed_out + frag.evicted + frag.inconsistent > 0 {
        r.say(
            Verdict::Warn,
            "fragments",
            &format!("{frag:?} (lost camera fragments: raise net.core.rmem_max)"),
        );
    }

    // 5. Joint readings.
    if let Some(last) = legs.back() {
        let legs: Vec<LegControlData> = legs.iter().copied().collect();
        check_joints(&mut r, last, &legs);
        let unfilled = last.p.iter().chain(&last.v).all(|&x| x == 0.0)
            && last.timestamp_us == 0
            && last.id == 0
            && last.robot_id == 0;
        r.say(
            if unfilled {
                Verdict::Info
            } else {
                Verdict::Warn
            },
            "leg_control_data unfilled fields",
            if unfilled {
                "p, v, timestamp_us, id, robot_id are 0, as the stock bridge leaves them"
            } else {
                "p/v/timestamps are non-zero: not the stock lcm_position bridge?"
            },
        );
    }
    if let Some(last) = imus.back() {
        let imus: Vec<StateEstimator> = imus.iter().copied().collect();
        let qn = last.quat.iter().map(|x| x * x).sum::<f32>().sqrt();
        let a = last.aBody.iter().map(|x| x * x).sum::<f32>().sqrt();
        if (qn - 1.0).abs() > 0.05 {
            r.say(
                Verdict::Fail,
                "imu quaternion",
                &format!("|quat| = {qn:.3}, expected 1 (w, x, y, z): IMU not filled?"),
            );
        } else {
            r.say(
                Verdict::Pass,
                "imu quaternion",
                &format!("|quat| = {qn:.3}, rpy = {:?}", last.rpy),
            );
        }
        r.say(
            if (5.0..15.0).contains(&a) {
                Verdict::Pass
            } else {
                Verdict::Warn
            },
            "imu accelerometer",
            &format!("|aBody| = {a:.2} m/s² (≈9.8 at rest)"),
        );
        let stale = imus
            .windows(2)
            .all(|w| w[0].quat == w[1].quat && w[0].omegaBody == w[1].omegaBody)
            && imus.len() > 10;
        if stale {
            r.say(
                Verdict::Warn,
                "imu freshness",
                "quat and gyro never changed: stale IMU (robot SDK link down?)",
            );
        }
        let unfilled = last
            .p
            .iter()
            .chain(&last.vWorld)
            .chain(&last.vBody)
            .chain(&last.omegaWorld)
            .chain(&last.aWorld)
            .all(|&x| x == 0.0);
        r.say(Verdict::Info, "state_estimator unfilled fields",
            if unfilled { "p, vWorld, vBody, omegaWorld, aWorld are 0 as the stock bridge leaves them (only rpy/quat carry attitude)" } else { "some never-filled fields are non-zero: not the stock bridge?" });
        let feet = last.contact_estimate;
        r.say(
            Verdict::Info,
            "foot force",
            &format!("contact_estimate = {feet:?} (raw footForce, FR FL RR RL; ~200+ in stance)"),
        );
    }
    if let Some(last) = rcs.back() {
        let sticks_ok = last
            .left_stick
            .iter()
            .chain(&last.right_stick)
            .all(|x| x.is_finite() && x.abs() <= 1.0);
        r.say(
            if sticks_ok {
                Verdict::Pass
            } else {
                Verdict::Warn
            },
            "remote",
            &format!(
                "mode {} sticks L{:?} R{:?} (knobs and two switches are never set by the bridge)",
                last.mode, last.left_stick, last.right_stick
            ),
        );
    }
    println!(
        "verdict: {}",
        match r.worst {
            Verdict::Fail => "FAIL",
            Verdict::Warn => "WARN",
            _ => "PASS",
        }
    );
    Ok(if r.worst == Verdict::Fail {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

fn spread(v: &[f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let std = (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / v.len() as f64).sqrt();
    (mean, std, v.iter().cloned().fold(0.0, f64::max))
}

/// Go1 joint ranges per (hip, thigh, calf), with a margin: readings outside mean the wrong order
/// or a different robot.
const JOINT_RANGES: [(f32, f32); 3] = [(-1.1, 1.1), (-0.9, 3.2), (-2.9, -0.7)];

fn check_joints(r: &mut Report, last: &LegControlData, legs: &[LegControlData]) {
    if last.q.iter().all(|&x| x == 0.0) {
        r.say(Verdict::Fail, "joint readings", "all 12 joint angles are exactly 0: the bridge has no robot state yet (robot off, or the SDK UDP link to 192.168.123.10 is down); the bridge would command its crouch (flaw F9)");
        return;
    }
    let mut bad = Vec::new();
    for (k, q) in last.q.iter().enumerate() {
        let (lo, hi) = JOINT_RANGES[k % 3];
        if !(lo..=hi).contains(q) {
            bad.push(format!("q[{k}]={q:.2}"));
        }
    }
    if bad.is_empty() {
        r.say(
            Verdict::Pass,
            "joint readings",
            &format!(
                "look like a Go1 in SDK order FR, FL, RR, RL (hip, thigh, calf): {:?}",
                last.q.map(|x| (x * 100.0).round() / 100.0)
            ),
        );
    } else {
        r.say(Verdict::Fail, "joint readings", &format!("outside Go1 (hip, thigh, calf) ranges for SDK order: {} — wrong joint order or not a Go1", bad.join(", ")));
    }
    if legs.len() > 10
        && legs
            .windows(2)
            .all(|w| w[0].q == w[1].q && w[0].qd == w[1].qd)
    {
        r.say(
            Verdict::Warn,
            "joint freshness",
            "q and qd never changed: real encoders always show noise; stale data?",
        );
    }
}
