//! Interop with the real LCM (PyPI lcm 1.5.3 and Debian liblcm-bin 1.3.1) over multicast on
//! loopback inside a private network namespace. Install the peers with scripts/setup-lcm.sh;
//! without them these tests print SKIPPED (and fail under CI=true, which must run them).

use wtw_testkit as common;

use common::{hex, unhex, RealLcm, TEST_URL};
use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use wtw_lcm::eventlog::{LogReader, LogWriter};
use wtw_lcm::transport::Lcm;
use wtw_lcm::url::UdpmUrl;

fn peer_script() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/peers/lcm_peer.py")
}

/// The four `typical` vectors on their channels, plus a 100 kB blob that needs LC03 fragments.
fn test_messages() -> Vec<(String, Vec<u8>)> {
    let v: Value = serde_json::from_str(
        &std::fs::read_to_string(common::data_dir().join("vectors.json")).unwrap(),
    )
    .unwrap();
    let mut out: Vec<(String, Vec<u8>)> = v["vectors"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|x| x["case"] == "typical" || x["case"] == "nonfinite")
        .map(|x| {
            (
                x["channel"].as_str().unwrap().to_string(),
                unhex(x["hex"].as_str().unwrap()),
            )
        })
        .collect();
    out.push((
        "blob100k".into(),
        (0..100_008u32).map(|i| (i % 253) as u8).collect(),
    ));
    out
}

fn receive_n(sub: &mut Lcm, n: usize, within: Duration) -> Vec<(String, Vec<u8>)> {
    let deadline = Instant::now() + within;
    let mut got = Vec::new();
    while got.len() < n {
        match sub.recv_until(Some(deadline)).unwrap() {
            Some(m) => got.push((m.channel.to_string(), m.payload.to_vec())),
            None => break,
        }
    }
    got
}

#[test]
fn real_python_publisher_reaches_our_subscriber() {
    let real = RealLcm::find();
    if !real.require("PyPI lcm", real.python.is_some())
        || !common::enter_netns("real_python_publisher_reaches_our_subscriber")
    {
        return;
    }
    let mut sub = Lcm::new(UdpmUrl::parse(TEST_URL).unwrap()).unwrap();
    sub.subscribe().unwrap();
    let messages = test_messages();
    let json: Vec<(String, String)> = messages.iter().map(|(c, d)| (c.clone(), hex(d))).collect();
    let mut child = Command::new(real.python.as_ref().unwrap())
        .arg(peer_script())
        .args(["pub", TEST_URL])
        .stdin(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&json).unwrap().as_bytes())
        .unwrap();
    let got = receive_n(&mut sub, messages.len(), Duration::from_secs(10));
    assert!(child.wait().unwrap().success());
    assert_eq!(
        got.len(),
        messages.len(),
        "received {} of {}",
        got.len(),
        messages.len()
    );
    for (g, m) in got.iter().zip(&messages) {
        assert_eq!(g.0, m.0);
        assert!(g.1 == m.1, "payload on {} differs", m.0);
    }
    assert_eq!(
        sub.reassembly_stats().completed,
        1,
        "the blob came in LC03 fragments"
    );
}

#[test]
fn our_publisher_reaches_real_python_subscriber() {
    let real = RealLcm::find();
    if !real.require("PyPI lcm", real.python.is_some())
        || !common::enter_netns("our_publisher_reaches_real_python_subscriber")
    {
        return;
    }
    let messages = test_messages();
    let mut child = Command::new(real.python.as_ref().unwrap())
        .arg(peer_script())
        .args(["sub", TEST_URL, &messages.len().to_string(), "10"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    assert_eq!(lines.next().unwrap().unwrap(), "READY");
    std::thread::sleep(Duration::from_millis(200));
    let mut publisher = Lcm::new(UdpmUrl::parse(TEST_URL).unwrap()).unwrap();
    for (c, d) in &messages {
        publisher.publish(c, d).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let got: Vec<String> = lines.map(|l| l.unwrap()).collect();
    assert!(child.wait().unwrap().success());
    assert_eq!(
        got.len(),
        messages.len(),
        "the real subscriber got {} of {}",
        got.len(),
        messages.len()
    );
    for (line, (c, d)) in got.iter().zip(&messages) {
        let (gc, gh) = line.split_once(' ').unwrap();
        assert_eq!(gc, c);
        assert!(gh == hex(d), "payload on {c} differs");
    }
}

/// A log written by us, from the real sample's first 300 events (utimes kept, so ~0.6 s).
fn write_our_log(path: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let sample = std::fs::read(common::data_dir().join("go1_sample.lcmlog")).unwrap();
    let mut w = LogWriter::new(std::fs::File::create(path).unwrap());
    let mut events = Vec::new();
    for ev in LogReader::new(sample.as_slice()).take(300) {
        let ev = ev.unwrap();
        w.write_event(ev.utime, &ev.channel, &ev.data).unwrap();
        events.push((ev.channel, ev.data));
    }
    w.flush().unwrap();
    events
}

#[test]
fn lcm_logplayer_replays_a_log_we_wrote() {
    let real = RealLcm::find();
    if !real.require("Debian lcm-logplayer", real.logplayer.is_some())
        || !common::enter_netns("lcm_logplayer_replays_a_log_we_wrote")
    {
        return;
    }
    let dir = std::env::temp_dir().join(format!("wtw-logplay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ours.lcmlog");
    let events = write_our_log(&path);
    let mut sub = Lcm::new(UdpmUrl::parse(TEST_URL).unwrap()).unwrap();
    sub.subscribe().unwrap();
    let mut player = Command::new(real.logplayer.as_ref().unwrap())
        .arg(format!("--lcm-url={TEST_URL}"))
        .arg(&path)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let got = receive_n(&mut sub, events.len(), Duration::from_secs(10));
    let _ = player.wait();
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(got.len(), events.len());
    assert!(got == events, "replayed messages differ from the log");
}

#[test]
fn real_lcm_logger_records_our_traffic_and_our_reader_reads_it() {
    let real = RealLcm::find();
    if !real.require("lcm-logger", real.logger.is_some())
        || !common::enter_netns("real_lcm_logger_records_our_traffic_and_our_reader_reads_it")
    {
        return;
    }
    let dir = std::env::temp_dir().join(format!("wtw-logger-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("theirs.lcmlog");
    let mut logger = Command::new(real.logger.as_ref().unwrap())
        .args(["-q", &format!("--lcm-url={TEST_URL}")])
        .arg(&path)
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let messages = test_messages();
    let mut publisher = Lcm::new(UdpmUrl::parse(TEST_URL).unwrap()).unwrap();
    for (c, d) in &messages {
        publisher.publish(c, d).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(300));
    // SIGINT so lcm-logger flushes and closes the file.
    let _ = Command::new("kill")
        .args(["-INT", &logger.id().to_string()])
        .status();
    let _ = logger.wait();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let logged: Vec<(String, Vec<u8>)> = LogReader::new(bytes.as_slice())
        .map(|e| e.unwrap())
        .map(|e| (e.channel, e.data))
        .collect();
    assert!(
        logged == messages,
        "lcm-logger's log differs from what we published ({} events)",
        logged.len()
    );
}
