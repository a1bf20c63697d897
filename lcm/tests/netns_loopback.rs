//! Our publisher → our subscriber over real multicast sockets, inside a private namespace.

use wtw_testkit as common;

use std::net::UdpSocket;
use std::time::{Duration, Instant};
use wtw_lcm::reassembly::ReassemblyLimits;
use wtw_lcm::transport::Lcm;
use wtw_lcm::url::UdpmUrl;
use wtw_lcm::*;

fn pair() -> (Lcm, Lcm) {
    let url = UdpmUrl::parse(common::TEST_URL).unwrap();
    let publisher = Lcm::new(url).unwrap();
    let mut subscriber = Lcm::new(url).unwrap();
    subscriber.subscribe().unwrap();
    (publisher, subscriber)
}

#[test]
fn short_and_fragmented_messages_round_trip_with_sequence_numbers() {
    if !common::enter_netns("short_and_fragmented_messages_round_trip_with_sequence_numbers") {
        return;
    }
    let (mut publisher, mut sub) = pair();
    let state = StateEstimator {
        rpy: [0.1, -0.2, 0.3],
        timestamp_us: 42,
        ..Default::default()
    };
    let big: Vec<u8> = (0..300_000u32).map(|i| (i * 31 % 251) as u8).collect();
    let big_sent = big.clone();
    // Publish from another thread while this one reads: a 300 kB burst overflows the default
    // socket receive buffer if nobody drains it.
    let sender = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(20));
        publisher
            .publish_message("state_estimator_data", &state)
            .unwrap();
        publisher.publish("camera1", &big_sent).unwrap();
        publisher.publish_self_test().unwrap();
        publisher.publish("after", b"x").unwrap();
    });

    let m = sub
        .recv_timeout(Duration::from_secs(2))
        .unwrap()
        .expect("state message");
    assert_eq!((m.channel, m.seqno), ("state_estimator_data", 0));
    assert_eq!(StateEstimator::decode(m.payload).unwrap(), state);
    let m = sub
        .recv_timeout(Duration::from_secs(2))
        .unwrap()
        .expect("fragmented message");
    assert_eq!((m.channel, m.seqno), ("camera1", 1));
    assert!(m.payload == big.as_slice());
    // seqno 2 was the self-test: skipped, not delivered.
    let m = sub
        .recv_timeout(Duration::from_secs(2))
        .unwrap()
        .expect("message after self-test");
    assert_eq!((m.channel, m.seqno, m.payload), ("after", 3, &b"x"[..]));
    assert_eq!(sub.stats().self_tests, 1);
    assert_eq!(sub.stats().fragments, 5);
    assert!(
        sub.recv_timeout(Duration::from_millis(50))
            .unwrap()
            .is_none(),
        "nothing else"
    );
    sender.join().unwrap();
}

#[test]
fn garbage_datagrams_are_counted_and_skipped() {
    if !common::enter_netns("garbage_datagrams_are_counted_and_skipped") {
        return;
    }
    let (mut publisher, mut sub) = pair();
    let raw = UdpSocket::bind("0.0.0.0:0").unwrap();
    let group = "239.255.76.67:7667";
    for junk in [
        &b""[..],
        b"LC0",
        b"LC02\0\0\0\x01no-nul",
        b"XXXXXXXXXXXX",
        b"LC03\0\0\0\x01\0\0\0\x10\0\0\0\x20\0\x01\0\x02abc",
    ] {
        raw.send_to(junk, group).unwrap();
    }
    publisher
        .publish_message(
            "rc_command",
            &RcCommand {
                mode: 3,
                ..Default::default()
            },
        )
        .unwrap();
    let m = sub
        .recv_timeout(Duration::from_secs(2))
        .unwrap()
        .expect("the good message");
    assert_eq!(m.channel, "rc_command");
    assert_eq!(RcCommand::decode(m.payload).unwrap().mode, 3);
    assert_eq!(sub.stats().malformed, 5);
}

#[test]
fn channel_filter_skips_unwanted_fragmented_traffic() {
    if !common::enter_netns("channel_filter_skips_unwanted_fragmented_traffic") {
        return;
    }
    let (mut publisher, mut sub) = pair();
    sub.set_channel_filter(Some(&["leg_control_data"]));
    sub.set_reassembly_limits(ReassemblyLimits {
        max_concurrent: 2,
        ..Default::default()
    });
    let sender = std::thread::spawn(move || {
        let camera = vec![7u8; 278_400];
        std::thread::sleep(Duration::from_millis(20));
        for _ in 0..20 {
            publisher.publish("camera1", &camera).unwrap();
            std::thread::sleep(Duration::from_millis(2));
        }
        publisher
            .publish_message(
                "leg_control_data",
                &LegControlData {
                    id: 9,
                    ..Default::default()
                },
            )
            .unwrap();
    });
    let m = sub
        .recv_timeout(Duration::from_secs(2))
        .unwrap()
        .expect("leg data");
    assert_eq!(LegControlData::decode(m.payload).unwrap().id, 9);
    sender.join().unwrap();
    let stats = sub.reassembly_stats();
    assert_eq!(
        stats.completed, 0,
        "unwanted camera frames are never reassembled"
    );
    assert!(stats.unwanted >= 15, "{stats:?}");
    assert_eq!(sub.stats().delivered, 1);
}

#[test]
fn timeout_returns_none_promptly() {
    if !common::enter_netns("timeout_returns_none_promptly") {
        return;
    }
    let (_publisher, mut sub) = pair();
    let t0 = Instant::now();
    assert!(sub
        .recv_timeout(Duration::from_millis(30))
        .unwrap()
        .is_none());
    let waited = t0.elapsed();
    assert!(
        waited >= Duration::from_millis(29) && waited < Duration::from_millis(200),
        "{waited:?}"
    );
}
