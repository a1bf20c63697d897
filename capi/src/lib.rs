//! C ABI of the wtw controller (`include/wtw.h`): an opaque handle created from a WTWB blob,
//! then `wtw_reset` / `wtw_step` at 50 Hz. The blob is copied once into an aligned buffer at
//! creation (the only allocation); every entry point catches panics so none crosses into C.

use std::panic::{catch_unwind, AssertUnwindSafe};
use wtw_core::controller::{ClockOrder, ControllerOptions, Fault, HistoryFill};
use wtw_core::policy::AnyShape;
use wtw_core::symmetry::{Inference, MaybeSymmetrized};
use wtw_core::weights::blob::Blob;
use wtw_core::{Command, Controller, JointTargets, SensorFrame, GO1_WTW};

/// Status codes (`wtw_status`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WtwStatus {
    Ok = 0,
    ErrNull = 1,
    ErrBlob = 2,
    ErrWeights = 3,
    ErrPanic = 4,
    ErrFaulted = 5,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WtwSensors {
    pub rpy: [f32; 3],
    pub quat: [f32; 4],
    pub gyro: [f32; 3],
    pub accel: [f32; 3],
    pub q: [f32; 12],
    pub qd: [f32; 12],
    pub tau_est: [f32; 12],
    pub foot_force: [f32; 4],
    pub timestamp_us: i64,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WtwCommand {
    pub values: [f32; 15],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WtwTargets {
    pub q_des: [f32; 12],
    pub qd_des: [f32; 12],
    pub kp: [f32; 12],
    pub kd: [f32; 12],
    pub tau_ff: [f32; 12],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WtwOptions {
    pub clock_order: i32,
    pub history_fill: i32,
    pub tilt_limit: f32,
    pub stale_ticks: i32,
    pub reset_gait_on_reset: i32,
}

impl From<&WtwSensors> for SensorFrame {
    fn from(s: &WtwSensors) -> Self {
        SensorFrame {
            rpy: s.rpy,
            quat: s.quat,
            gyro: s.gyro,
            accel: s.accel,
            // Not in the C struct: the WTW policy does not observe base velocity.
            v_body: [0.0; 3],
            v_world: [0.0; 3],
            q: s.q,
            qd: s.qd,
            tau_est: s.tau_est,
            foot_force: s.foot_force,
            timestamp_us: s.timestamp_us,
        }
    }
}

impl From<JointTargets> for WtwTargets {
    fn from(t: JointTargets) -> Self {
        WtwTargets {
            q_des: t.q_des,
            qd_des: t.qd_des,
            kp: t.kp,
            kd: t.kd,
            tau_ff: t.tau_ff,
        }
    }
}

impl From<ControllerOptions> for WtwOptions {
    fn from(o: ControllerOptions) -> Self {
        WtwOptions {
            clock_order: (o.clock_order == ClockOrder::Sim) as i32,
            history_fill: (o.history_fill == HistoryFill::RepeatFirstFrame) as i32,
            tilt_limit: o.tilt_limit,
            stale_ticks: o.stale_ticks.map_or(0, |n| n.min(i32::MAX as u32) as i32),
            reset_gait_on_reset: o.reset_gait_on_reset as i32,
        }
    }
}

impl WtwOptions {
    fn to_core(self) -> ControllerOptions {
        ControllerOptions {
            clock_order: if self.clock_order == 1 {
                ClockOrder::Sim
            } else {
                ClockOrder::Deploy
            },
            history_fill: if self.history_fill == 1 {
                HistoryFill::RepeatFirstFrame
            } else {
                HistoryFill::Zeros
            },
            // A NaN or negative limit would disable the trip silently: fall back to the default.
            tilt_limit: if self.tilt_limit.is_finite() && self.tilt_limit > 0.0 {
                self.tilt_limit
            } else {
                ControllerOptions::default().tilt_limit
            },
            stale_ticks: (self.stale_ticks > 0).then_some(self.stale_ticks as u32),
            reset_gait_on_reset: self.reset_gait_on_reset != 0,
        }
    }
}

pub fn fault_code(f: Option<Fault>) -> i32 {
    match f {
        None => 0,
        Some(Fault::NonFiniteSensors) => 1,
        Some(Fault::NonFiniteCommand) => 2,
        Some(Fault::NonFiniteOutput) => 3,
        Some(Fault::PolicyInput) => 4,
        Some(Fault::StaleSensors) => 5,
        Some(Fault::Tilt) => 6,
    }
}

/// The opaque handle. Field order matters: the controller (which borrows the blob) drops first.
/// The blob may hold either policy shape the project uses — the published WTW one (30 × 70
/// history) or the reduced ones the trainer exports (5 or 15 frames; the embedded default is 15) —
/// and the blob's tensor shapes decide (fixed-size types, no heap at run time). A blob marked
/// `meta.inference` = 1 runs mirror-symmetrized (two inferences per tick), as `wtw-sim` and
/// `wtw-go1` run it.
pub struct WtwController {
    controller: Controller<MaybeSymmetrized<'static, AnyShape<'static>, 2100>, 30>,
    _blob: Box<[u64]>,
    poisoned: bool,
}

impl WtwController {
    /// Copies `bytes` into an aligned buffer and builds the controller on it.
    pub fn new(bytes: &[u8], options: ControllerOptions) -> Result<Box<Self>, WtwStatus> {
        let mut words = vec![0u64; bytes.len().div_ceil(8)].into_boxed_slice();
        // SAFETY: viewing an owned u64 buffer as bytes (no alignment or validity constraints).
        let aligned: &mut [u8] =
            unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr() as *mut u8, bytes.len()) };
        aligned.copy_from_slice(bytes);
        // SAFETY: the buffer is heap-allocated and owned by the handle, which drops the
        // controller (the only borrower) before the buffer and never moves the allocation.
        let stable: &'static [u8] =
            unsafe { std::slice::from_raw_parts(words.as_ptr() as *const u8, bytes.len()) };
        let blob = Blob::parse(stable).map_err(|_| WtwStatus::ErrBlob)?;
        let policy = AnyShape::load_modules(&blob, &blob).map_err(|_| WtwStatus::ErrWeights)?;
        // Run as the file says (`meta.inference`: as trained, or mirror-symmetrized).
        let inference = Inference::from_source(&blob).map_err(|_| WtwStatus::ErrWeights)?;
        let policy = MaybeSymmetrized::new(policy, inference, &GO1_WTW);
        let controller =
            Controller::new(policy, GO1_WTW, options).map_err(|_| WtwStatus::ErrWeights)?;
        Ok(Box::new(WtwController {
            controller,
            _blob: words,
            poisoned: false,
        }))
    }

    pub fn reset(&mut self) -> WtwTargets {
        self.controller.reset().into()
    }

    pub fn step(&mut self, sensors: &WtwSensors, command: &WtwCommand) -> WtwTargets {
        self.controller
            .step(&sensors.into(), &Command::from_array(command.values))
            .into()
    }

    pub fn fault(&self) -> Option<Fault> {
        self.controller.fault()
    }
}

/// Runs `f`, turning a panic into `ErrPanic` (and poisoning the handle, if any).
fn guarded(f: impl FnOnce() -> WtwStatus) -> WtwStatus {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(WtwStatus::ErrPanic)
}

#[no_mangle]
pub extern "C" fn wtw_default_options() -> WtwOptions {
    ControllerOptions::default().into()
}

#[no_mangle]
pub extern "C" fn wtw_idle_command() -> WtwCommand {
    WtwCommand {
        values: Command::IDLE_TROT.to_array(),
    }
}

/// # Safety
/// `blob` must point to `len` readable bytes; `options` is NULL or valid; `out` is writable.
#[no_mangle]
pub unsafe extern "C" fn wtw_create(
    blob: *const u8,
    len: usize,
    options: *const WtwOptions,
    out: *mut *mut WtwController,
) -> WtwStatus {
    guarded(|| {
        if blob.is_null() || out.is_null() {
            return WtwStatus::ErrNull;
        }
        // SAFETY: the caller promises `len` readable bytes at `blob`.
        let bytes = unsafe { std::slice::from_raw_parts(blob, len) };
        // SAFETY: `options` is NULL or points to a valid struct (caller's promise).
        let opts =
            unsafe { options.as_ref() }.map_or_else(ControllerOptions::default, |o| o.to_core());
        match WtwController::new(bytes, opts) {
            Ok(handle) => {
                // SAFETY: `out` is non-null and writable.
                unsafe { *out = Box::into_raw(handle) };
                WtwStatus::Ok
            }
            Err(e) => e,
        }
    })
}

/// # Safety
/// `c` is a handle from `wtw_create`; `out` is writable.
#[no_mangle]
pub unsafe extern "C" fn wtw_reset(c: *mut WtwController, out: *mut WtwTargets) -> WtwStatus {
    // SAFETY: pointers come from the caller, checked for NULL.
    let (Some(c), Some(out)) = (unsafe { c.as_mut() }, unsafe { out.as_mut() }) else {
        return WtwStatus::ErrNull;
    };
    *out = WtwTargets::from(JointTargets::damping(GO1_WTW.safe_kd));
    if c.poisoned {
        return WtwStatus::ErrPanic;
    }
    let status = guarded(|| {
        *out = c.reset();
        WtwStatus::Ok
    });
    c.poisoned |= status == WtwStatus::ErrPanic;
    status
}

/// # Safety
/// `c` is a handle from `wtw_create`; `sensors` and `command` are readable; `out` is writable.
#[no_mangle]
pub unsafe extern "C" fn wtw_step(
    c: *mut WtwController,
    sensors: *const WtwSensors,
    command: *const WtwCommand,
    out: *mut WtwTargets,
) -> WtwStatus {
    // SAFETY: pointers come from the caller, checked for NULL.
    let refs = unsafe { (c.as_mut(), sensors.as_ref(), command.as_ref(), out.as_mut()) };
    let (Some(c), Some(sensors), Some(command), Some(out)) = refs else {
        if let Some(out) = unsafe { out.as_mut() } {
            *out = WtwTargets::from(JointTargets::damping(GO1_WTW.safe_kd));
        }
        return WtwStatus::ErrNull;
    };
    *out = WtwTargets::from(JointTargets::damping(GO1_WTW.safe_kd));
    if c.poisoned {
        return WtwStatus::ErrPanic;
    }
    let status = guarded(|| {
        *out = c.step(sensors, command);
        if c.fault().is_some() {
            WtwStatus::ErrFaulted
        } else {
            WtwStatus::Ok
        }
    });
    c.poisoned |= status == WtwStatus::ErrPanic;
    status
}

/// # Safety
/// `c` is NULL or a handle from `wtw_create`.
#[no_mangle]
pub unsafe extern "C" fn wtw_fault_code(c: *const WtwController) -> i32 {
    // SAFETY: NULL-checked caller pointer.
    unsafe { c.as_ref() }.map_or(0, |c| fault_code(c.fault()))
}

/// # Safety
/// `c` is NULL or a handle from `wtw_create`, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn wtw_destroy(c: *mut WtwController) {
    if !c.is_null() {
        // SAFETY: the handle was made by Box::into_raw in wtw_create.
        let _ = catch_unwind(AssertUnwindSafe(|| drop(unsafe { Box::from_raw(c) })));
    }
}

#[no_mangle]
pub extern "C" fn wtw_status_str(s: WtwStatus) -> *const std::ffi::c_char {
    let text: &'static [u8] = match s {
        WtwStatus::Ok => b"ok\0",
        WtwStatus::ErrNull => b"a required pointer was NULL\0",
        WtwStatus::ErrBlob => b"weights blob failed validation\0",
        WtwStatus::ErrWeights => b"weights do not fit the WTW networks\0",
        WtwStatus::ErrPanic => b"internal error caught at the C boundary\0",
        WtwStatus::ErrFaulted => b"controller faulted: damping\0",
    };
    text.as_ptr() as *const std::ffi::c_char
}

#[no_mangle]
pub extern "C" fn wtw_abi_size(which: i32) -> usize {
    use std::mem::{offset_of, size_of};
    match which {
        0 => size_of::<WtwSensors>(),
        1 => size_of::<WtwCommand>(),
        2 => size_of::<WtwTargets>(),
        3 => size_of::<WtwOptions>(),
        10 => offset_of!(WtwSensors, rpy),
        11 => offset_of!(WtwSensors, quat),
        12 => offset_of!(WtwSensors, gyro),
        13 => offset_of!(WtwSensors, accel),
        14 => offset_of!(WtwSensors, q),
        15 => offset_of!(WtwSensors, qd),
        16 => offset_of!(WtwSensors, tau_est),
        17 => offset_of!(WtwSensors, foot_force),
        18 => offset_of!(WtwSensors, timestamp_us),
        _ => 0,
    }
}
