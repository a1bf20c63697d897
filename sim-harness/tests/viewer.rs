//! `wtw-sim run --viewer`: one clear line where there is no display; under a virtual X display
//! (Xvfb) a real window that shows the run, paced at real time.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_wtw-sim");

#[test]
fn without_a_display_the_viewer_refuses_in_one_line() {
    let out = Command::new(BIN)
        .args(["run", "--scenario", "trot", "--seconds", "1", "--viewer"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let line = wtw_testkit::refused_in_one_line(&out, "--viewer without a display");
    assert!(
        line.contains("needs a display") && line.contains("--video"),
        "{line}"
    );
}

/// Distinct pixel values of an X screen dump (xwd's format: a big-endian header, then the
/// colour map, then the pixels).
fn xwd_distinct_pixels(d: &[u8]) -> usize {
    let word = |i: usize| u32::from_be_bytes([d[4 * i], d[4 * i + 1], d[4 * i + 2], d[4 * i + 3]]);
    let (header, height, bytes_per_line, ncolors) = (word(0), word(5), word(12), word(19));
    let start = header as usize + 12 * ncolors as usize;
    let pixels = &d[start..start + (bytes_per_line * height) as usize];
    let mut seen: Vec<&[u8]> = pixels.chunks(4).collect();
    seen.sort();
    seen.dedup();
    seen.len()
}

#[test]
fn under_xvfb_the_viewer_shows_the_run_at_real_time() {
    let have = |tool: &str| {
        Command::new("sh")
            .args(["-c", &format!("command -v {tool}")])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    };
    if !(have("Xvfb") && have("xwd")) {
        let msg = "SKIPPED: Xvfb/xwd not installed (scripts/setup.sh installs them)";
        assert!(!wtw_testkit::in_ci(), "{msg}; this test must run here");
        eprintln!("{msg}");
        return;
    }
    let display = format!(":{}", 50 + std::process::id() % 40);
    let mut xvfb = Command::new("Xvfb")
        .args([
            display.as_str(),
            "-screen",
            "0",
            "800x600x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let started = Instant::now();
    let run = Command::new(BIN)
        .args(["run", "--scenario", "trot", "--seconds", "3", "--viewer"])
        .env("DISPLAY", &display)
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2000));
    let shot = Command::new("xwd")
        .args(["-root", "-silent", "-display", &display])
        .output()
        .unwrap();
    let out = run.wait_with_output().unwrap();
    let elapsed = started.elapsed();
    let _ = xvfb.kill();
    let _ = xvfb.wait();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("viewer: 150 frames shown"), "{stdout}");
    assert!(
        elapsed >= Duration::from_millis(2900),
        "paced at real time: {elapsed:?}"
    );
    assert!(shot.status.success());
    let distinct = xwd_distinct_pixels(&shot.stdout);
    assert!(
        distinct > 50,
        "the screen shows a scene ({distinct} distinct pixels)"
    );
}
