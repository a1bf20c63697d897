//! `wtw-testkit`: what the workspace's socket and end-to-end tests share. Socket tests run inside
//! a private network namespace (`unshare -n`) where only `lo` exists and 239.0.0.0/8 is routed
//! to it, so multicast test traffic never leaves this machine; the real LCM's tools are found
//! where scripts/setup-lcm.sh puts them.
//!
//! A test whose tools are missing is skipped with a message on a developer's machine, and fails
//! under CI (`CI=true`) or when `WTW_NO_SKIP=1` (which `scripts/test.sh` sets): the README's test
//! command never passes a test it did not run.

use std::path::PathBuf;
use std::process::Command;

pub const TEST_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/lcm")
}

pub fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

pub fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Skipping is refused: under CI, or when the test command asks for every test to run.
pub fn in_ci() -> bool {
    let set = |k: &str| {
        std::env::var(k)
            .map(|v| v == "true" || v == "1")
            .unwrap_or(false)
    };
    set("CI") || set("WTW_NO_SKIP")
}

/// True when the caller is already inside the namespace and should run the test body. Otherwise
/// re-runs this one test inside a fresh namespace, asserts it passed, and returns false. Where
/// namespaces are unavailable (not root) the test is skipped with a message, except under CI.
pub fn enter_netns(test_name: &str) -> bool {
    if std::env::var_os("WTW_IN_NETNS").is_some() {
        return true;
    }
    let usable = Command::new("unshare")
        .args(["-n", "true"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !usable {
        let msg = format!("SKIPPED {test_name}: `unshare -n` is not permitted here (needs root or user namespaces)");
        if in_ci() {
            panic!("{msg}; CI must run this test");
        }
        eprintln!("{msg}");
        return false;
    }
    // One namespace child at a time: the timing tests must not share the 2 cores with each other.
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _turn = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let exe = std::env::current_exe().unwrap();
    let script = r#"ip link set lo up && ip route add 239.0.0.0/8 dev lo && exec "$0" --exact "$1" --nocapture --test-threads=1"#;
    let out = Command::new("unshare")
        .args(["-n", "sh", "-c", script])
        .arg(&exe)
        .arg(test_name)
        .env("WTW_IN_NETNS", "1")
        .env("LCM_DEFAULT_URL", TEST_URL)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    print!("{stdout}");
    eprint!("{stderr}");
    assert!(
        out.status.success(),
        "{test_name} failed inside the namespace"
    );
    assert!(
        stdout.contains("1 passed"),
        "{test_name} did not run inside the namespace"
    );
    false
}

/// The real LCM's tools, if installed (scripts/setup-lcm.sh).
pub struct RealLcm {
    /// A Python with `import lcm` working (PyPI lcm 1.5.3).
    pub python: Option<PathBuf>,
    /// Debian's /usr/bin/lcm-logplayer (liblcm-bin).
    pub logplayer: Option<PathBuf>,
    /// lcm-logger (Debian or the PyPI wheel's ELF binary).
    pub logger: Option<PathBuf>,
}

fn python_has_lcm(p: &PathBuf) -> bool {
    Command::new(p)
        .args(["-c", "import lcm"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| PathBuf::from(d).join(name))
        .find(|p| p.is_file())
}

impl RealLcm {
    pub fn find() -> RealLcm {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut pythons: Vec<PathBuf> = Vec::new();
        if let Some(p) = std::env::var_os("WTW_LCM_PYTHON") {
            pythons.push(p.into());
        }
        if let Some(v) = std::env::var_os("WTW_LCM_VENV") {
            pythons.push(PathBuf::from(v).join("bin/python"));
        }
        pythons.push(root.join("target/lcm-venv/bin/python"));
        pythons.push(PathBuf::from("python3"));
        let python = pythons.into_iter().find(python_has_lcm);
        RealLcm {
            python,
            logplayer: which("lcm-logplayer"),
            logger: which("lcm-logger"),
        }
    }

    /// Skips (with a message) when a needed tool is missing, or fails under CI.
    pub fn require(&self, what: &str, have: bool) -> bool {
        if have {
            return true;
        }
        let msg =
            format!("SKIPPED: the real LCM ({what}) is not installed; run scripts/setup-lcm.sh");
        if in_ci() {
            panic!("{msg}; CI must run the interop tests");
        }
        eprintln!("{msg}");
        false
    }
}

/// Asserts that a command failed with exactly one non-empty line on stderr, and returns it (the
/// CLIs' promise for bad input: one line that names what is wrong).
pub fn refused_in_one_line(out: &std::process::Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{what}: accepted");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: {err}");
    lines[0].to_string()
}

/// Declares a counting global allocator for this test binary, an `allocations_during(f)` that
/// returns how many allocations `f` made, and `ticks_allocate_nothing(policy)` (for the
/// no-allocation checks; keep such a check the only test of its binary).
#[macro_export]
macro_rules! counting_allocator {
    () => {
        struct Counting;
        static ALLOCATIONS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

        unsafe impl std::alloc::GlobalAlloc for Counting {
            unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
                ALLOCATIONS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                unsafe { std::alloc::System.alloc(layout) }
            }
            unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
                unsafe { std::alloc::System.dealloc(ptr, layout) }
            }
        }

        #[global_allocator]
        static GLOBAL: Counting = Counting;

        /// Allocations made by `f` (anywhere in the process: run such tests one per binary or
        /// accept that a parallel test may be counted — they are asserted to be 0).
        #[allow(dead_code)]
        fn allocations_during(f: impl FnOnce()) -> usize {
            let before = ALLOCATIONS.load(std::sync::atomic::Ordering::SeqCst);
            f();
            ALLOCATIONS.load(std::sync::atomic::Ordering::SeqCst) - before
        }

        /// 300 ticks: reset, steps, a warm-up before each, a reset at 100, a NaN joint at 150 (the
        /// fault path: damping from then on), a reset at 200 and good steps after it.
        #[allow(dead_code)]
        fn ticks_allocate_nothing<P: wtw_core::Policy>(policy: P) {
            let mut c = wtw_core::Controller::<_, 30>::new(
                policy,
                wtw_core::GO1_WTW,
                wtw_core::ControllerOptions::default(),
            )
            .unwrap();
            let mut sensors = wtw_core::SensorFrame::at_rest(wtw_core::GO1_WTW.default_pose_sdk());
            let mut sum = 0.0f32;
            let mut faulted = false;
            let n = allocations_during(|| {
                c.reset();
                for k in 0..300i64 {
                    sensors.timestamp_us = k * 20_000;
                    sensors.q[k as usize % 12] += 0.001;
                    let mut s = sensors;
                    if k == 150 {
                        s.q[4] = f32::NAN;
                    }
                    c.warm();
                    let t = c.step(&s, &wtw_core::Command::IDLE_TROT);
                    sum += t.q_des[0];
                    faulted |= c.fault().is_some();
                    if k == 100 || k == 200 {
                        c.reset();
                    }
                }
            });
            assert!(sum.is_finite());
            assert!(faulted, "the fault path was taken");
            assert_eq!(n, 0, "allocations during control steps");
        }
    };
}
