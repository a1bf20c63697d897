//! Runs 50 controller ticks on a standing robot with weights embedded in the binary — with the
//! published WTW shape (the stand-in body), the project's trained default policy (the core's
//! `default-policy` blob, 15 frames) and the first trained policy, `policies/go1-trot-small`
//! (the reduced 5-frame shape) — prints the
//! first joint targets of each, and exits 0 only if every target was finite, within limits and not the safe state.
//! The blob's tensor shapes pick the policy type (`AnyShape`, fixed sizes, no heap). No std,
//! no heap, no libc: the entry point, `memcpy`/`memset` and the exit are written here.
#![no_std]
#![no_main]

use core::fmt::Write;
use core::mem::MaybeUninit;
use wtw_core::policy::AnyShape;
use wtw_core::symmetry::{Inference, MaybeSymmetrized};
use wtw_core::weights::blob::{Aligned, Blob};
use wtw_core::{Command, Controller, ControllerOptions, SensorFrame, GO1_WTW};

/// The weights, in the binary's read-only data, 64-byte aligned so they are read in place.
static BLOB: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/policy.wtwb")));

/// A slot's policy: any shape, run as its blob says.
type Flown = MaybeSymmetrized<'static, AnyShape<'static>, 2100>;

/// The validated blob index and the controller live in statics (.bss): no heap, and the stack
/// only carries one tick's activations.
/// One of each per policy flown (0: the stand-in WTW shape, 1: the default policy, 2: the
/// 5-frame trot-small, 3: trot-small marked to run symmetrized).
static mut BLOB_INDEX: [MaybeUninit<Blob<'static>>; SLOTS] =
    [const { MaybeUninit::uninit() }; SLOTS];
static mut CONTROLLER: [MaybeUninit<Controller<Flown, 30>>; SLOTS] =
    [const { MaybeUninit::uninit() }; SLOTS];
const SLOTS: usize = 4;

/// The reduced 5-frame shape (`policies/go1-trot-small`, the first default), so the link proof
/// covers every trained shape.
static TROT_SMALL: &Aligned<[u8]> = &Aligned(*include_bytes!(
    "../../../policies/go1-trot-small/policy.wtwb"
));
/// The same, marked `meta.inference` = 1 by build.rs: the slot runs it symmetrized.
static TROT_SMALL_SYMMETRIZED: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(
    env!("OUT_DIR"),
    "/trot-small-symmetrized.wtwb"
)));

core::arch::global_asm!(
    ".globl _start",
    "_start:",
    "xor rbp, rbp",
    "and rsp, -16", // SSE code needs a 16-byte aligned stack
    "call {main}",
    "ud2",
    main = sym rust_main,
);

fn sys_write(fd: usize, bytes: &[u8]) {
    unsafe {
        core::arch::asm!("syscall", inlateout("rax") 1usize => _, in("rdi") fd, in("rsi") bytes.as_ptr(),
                         in("rdx") bytes.len(), lateout("rcx") _, lateout("r11") _, options(nostack));
    }
}

fn sys_exit(code: i32) -> ! {
    unsafe {
        core::arch::asm!("syscall", in("rax") 231usize, in("rdi") code as usize, options(noreturn, nostack));
    }
}

struct Stdout {
    buf: [u8; 1024],
    len: usize,
}
impl Write for Stdout {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        // Truncates when full; no index can fail (the link proof below forbids it).
        let free = self.buf.get_mut(self.len..).unwrap_or(&mut []);
        let n = s.len().min(free.len());
        for (d, b) in free.iter_mut().zip(s.as_bytes()) {
            *d = *b;
        }
        self.len += n;
        Ok(())
    }
}

/// A float printed with 4 decimals through integer formatting: core's float formatting
/// (`{:.4}`) keeps bounds checks that the optimiser cannot remove, which the link proof refuses.
struct Fixed4(f32);

impl core::fmt::Display for Fixed4 {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if !self.0.is_finite() {
            return f.write_str("non-finite");
        }
        // `as` saturates: no overflow whatever the value.
        let scaled = (self.0 as f64 * 1e4 + if self.0 < 0.0 { -0.5 } else { 0.5 }) as i64;
        let sign = if scaled < 0 { "-" } else { "" };
        let m = scaled.unsigned_abs();
        write!(f, "{sign}{}.{:04}", m / 10_000, m % 10_000)
    }
}

extern "C" fn rust_main() -> ! {
    let mut out = Stdout {
        buf: [0; 1024],
        len: 0,
    };
    let code = run(&mut out);
    sys_write(1, out.buf.get(..out.len).unwrap_or(&[]));
    sys_exit(code)
}

fn run(out: &mut Stdout) -> i32 {
    let code = fly(out, 0, "stand-in WTW shape", &BLOB.0);
    if code != 0 {
        return code;
    }
    let code = fly(out, 1, "default policy", wtw_core::default_policy::wtwb());
    if code != 0 {
        return code;
    }
    let code = fly(out, 2, "5-frame trot-small policy", &TROT_SMALL.0);
    if code != 0 {
        return code;
    }
    fly(
        out,
        3,
        "trot-small marked symmetrized",
        &TROT_SMALL_SYMMETRIZED.0,
    )
}

/// 50 ticks with the policy in `bytes`; slot `k` of the statics holds its blob index and
/// controller.
fn fly(out: &mut Stdout, k: usize, label: &str, bytes: &'static [u8]) -> i32 {
    // Every input through `black_box`: the optimiser may not use the embedded bytes, the config
    // or the sensor values to prove a panic path unreachable — the link proof (below) must hold
    // for any blob, config, sensors and commands.
    use core::hint::black_box;
    let bytes = black_box(bytes);
    // SAFETY: single-threaded; each slot is written once here, before any use of it.
    let blob: &'static Blob<'static> = match Blob::parse(bytes) {
        Ok(b) => unsafe { (*core::ptr::addr_of_mut!(BLOB_INDEX))[k].write(b) },
        Err(e) => {
            let _ = writeln!(out, "blob rejected: {e}");
            return 2;
        }
    };
    let policy = match AnyShape::load_modules(blob, blob) {
        Ok(p) => p,
        Err(e) => {
            let _ = writeln!(out, "weights rejected: {e}");
            return 3;
        }
    };
    // Run as the blob says (`meta.inference`: as trained, or mirror-symmetrized), as `wtw-sim`,
    // `wtw-go1` and the C ABI do.
    let inference = match Inference::from_source(blob) {
        Ok(i) => i,
        Err(e) => {
            let _ = writeln!(out, "weights rejected: {e}");
            return 3;
        }
    };
    let policy = MaybeSymmetrized::new(policy, inference, &GO1_WTW);
    let config = black_box(GO1_WTW);
    let options = black_box(ControllerOptions::default());
    let Ok(c) = Controller::<_, 30>::new(policy, config, options) else {
        return 4;
    };
    // SAFETY: as above; from here on the controller is only reached through this reference.
    let controller = unsafe { (*core::ptr::addr_of_mut!(CONTROLLER))[k].write(c) };
    let mut sensors = SensorFrame::at_rest(GO1_WTW.default_pose_sdk());
    let mut targets = controller.reset();
    let mut ok = true;
    for tick in 1..=50 {
        sensors.timestamp_us = tick * 20_000;
        targets = controller.step(black_box(&sensors), black_box(&Command::IDLE_TROT));
        ok &= !targets.is_damping() && targets.q_des.iter().all(|q| q.is_finite());
    }
    let latent = controller.last_report().policy.latent;
    let q = targets.q_des;
    let _ = writeln!(
        out,
        "wtw-nostd-link: {label}: {}, 50 ticks, ok={ok}, latent=({}, {}), q_des[FR]=({}, {}, {})",
        match inference {
            Inference::AsTrained => "as trained",
            Inference::Symmetrized => "symmetrized",
        },
        Fixed4(latent[0]),
        Fixed4(latent[1]),
        Fixed4(q[0]),
        Fixed4(q[1]),
        Fixed4(q[2])
    );
    if ok {
        0
    } else {
        1
    }
}

/// The link-time proof that nothing here can panic. The handler calls a symbol defined nowhere,
/// so the link succeeds only if the optimiser removed every path to it: no bounds check,
/// `unwrap`, `clamp` assertion or overflow check left anywhere in the blob reader, the loaders,
/// `Controller::new/reset/step` or this file, for any input (they all pass through
/// `black_box`). A reachable panic fails the build with "undefined reference to
/// `wtw_nostd_link_panic_is_reachable`" (scripts/nostd-link.sh, in CI). Release profile only:
/// without optimisation the checks are not removed, so the debug build keeps a real handler, as
/// does feature `find-panics` (build with it, then look for calls to `core::panicking` in
/// `objdump -d` to find what the proof refused).
#[cfg(not(any(debug_assertions, feature = "find-panics")))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    extern "C" {
        fn wtw_nostd_link_panic_is_reachable() -> !;
    }
    // SAFETY: never runs — the program does not link while this call is reachable.
    unsafe { wtw_nostd_link_panic_is_reachable() }
}

#[cfg(any(debug_assertions, feature = "find-panics"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    sys_write(2, b"panic\n");
    sys_exit(101)
}

#[no_mangle]
extern "C" fn rust_eh_personality() {}

// The compiler lowers copies and fills to these; with no libc the binary provides them.
#[no_mangle]
unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    let mut i = 0;
    while i < n {
        unsafe { core::ptr::write_volatile(dst.add(i), *src.add(i)) };
        i += 1;
    }
    dst
}
#[no_mangle]
unsafe extern "C" fn memmove(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    if (dst as usize) < (src as usize) {
        unsafe { memcpy(dst, src, n) }
    } else {
        let mut i = n;
        while i > 0 {
            i -= 1;
            unsafe { core::ptr::write_volatile(dst.add(i), *src.add(i)) };
        }
        dst
    }
}
#[no_mangle]
unsafe extern "C" fn memset(dst: *mut u8, c: i32, n: usize) -> *mut u8 {
    let mut i = 0;
    while i < n {
        unsafe { core::ptr::write_volatile(dst.add(i), c as u8) };
        i += 1;
    }
    dst
}
#[no_mangle]
unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    let mut i = 0;
    while i < n {
        let (x, y) = unsafe { (*a.add(i), *b.add(i)) };
        if x != y {
            return x as i32 - y as i32;
        }
        i += 1;
    }
    0
}
#[no_mangle]
unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    unsafe { memcmp(a, b, n) }
}
