//! `wtw-rt`: puts the calling thread on the kernel's real-time FIFO scheduler and, where asked,
//! locks the process's memory, so the 50 Hz control tick is not delayed by ordinary work sharing its cores
//! (a camera stream, a log writer, a build) or by a page fault.
//!
//! Why a crate of its own: the two system calls need `unsafe` FFI, and `wtw-hal-go1` forbids
//! `unsafe`. Here it is two calls with their arguments checked first, behind [`make_realtime`].
//!
//! Measured (hal-go1's `netns_runner` flood test, two busy loops on both of the machine's cores
//! beside it; docs/hal-go1.md): as an ordinary thread the loop missed fresh state in more than 3
//! ticks of 100 in 2 of 4 runs; on SCHED_FIFO in none of 4, period p99 20.04–20.06 ms.
//! Locking memory made the runner worse on that machine (11–102 ms stalls in 4 of 7 runs), so
//! `wtw-go1 run` locks only with `--mlock`.
#![forbid(unsafe_op_in_unsafe_fn)]

use core::fmt;

/// What [`make_realtime`] was granted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grant {
    /// The SCHED_FIFO priority the calling thread now runs at.
    pub priority: i32,
    /// Whether the process's pages, present and future, are locked in RAM (`mlockall`).
    pub memory_locked: bool,
}

/// Why the calling thread is not real-time. It runs on as before: the priority and the memory
/// lock limit are checked before any call, and if locking memory fails after the scheduler
/// accepted, the thread's previous policy and priority are put back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RealtimeError {
    /// The priority is outside the range the kernel gives SCHED_FIFO (1–99 on Linux).
    PriorityOutOfRange { priority: i32, min: i32, max: i32 },
    /// The kernel refused: `call` failed with `errno` (EPERM: needs root, CAP_SYS_NICE or an
    /// `rtprio` limit, e.g. `ulimit -r 99`; ENOMEM from mlockall: raise `ulimit -l`).
    Refused { call: &'static str, errno: i32 },
    /// Locking memory was asked for, but this process is not root and its `RLIMIT_MEMLOCK` is
    /// finite: `mlockall(MCL_FUTURE)` would then make allocations past the limit fail later,
    /// mid-run (an abort, with no damping sent). Raise it (`ulimit -l unlimited`) or do not lock.
    MemoryLockLimited { limit_bytes: u64 },
    /// Not Linux: no real-time scheduling is implemented for this OS.
    Unsupported,
}

impl fmt::Display for RealtimeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            RealtimeError::PriorityOutOfRange { priority, min, max } => write!(
                f,
                "real-time priority {priority} is outside SCHED_FIFO's {min}..={max}"
            ),
            RealtimeError::Refused { call, errno } => write!(
                f,
                "{call} refused: {} (real-time scheduling needs root, CAP_SYS_NICE or `ulimit -r`; locking memory may need `ulimit -l`)",
                std::io::Error::from_raw_os_error(errno)
            ),
            RealtimeError::MemoryLockLimited { limit_bytes } => write!(
                f,
                "locking memory refused before trying: not root and `ulimit -l` is {} kB (allocations past it would fail mid-run); run `ulimit -l unlimited` first, or do not lock memory",
                limit_bytes / 1024
            ),
            RealtimeError::Unsupported => {
                write!(f, "real-time scheduling is implemented for Linux only")
            }
        }
    }
}

impl std::error::Error for RealtimeError {}

/// Moves the calling thread to SCHED_FIFO at `priority` and, with `lock_memory`, locks all of the
/// process's pages, present and future (`mlockall(MCL_CURRENT | MCL_FUTURE)`).
///
/// Threads the caller starts afterwards inherit the policy (Linux's default), so start helper
/// threads that must not preempt the loop before calling this.
pub fn make_realtime(priority: i32, lock_memory: bool) -> Result<Grant, RealtimeError> {
    imp::make_realtime(priority, lock_memory)
}

/// Whether [`make_realtime`]`(priority, false)` would be granted to a thread of this process:
/// asked on a throwaway thread, so the caller's scheduler is left as it is (`wtw-go1 doctor`,
/// and tests that expect a grant or a refusal).
pub fn would_grant(priority: i32) -> Result<(), RealtimeError> {
    std::thread::spawn(move || make_realtime(priority, false).map(|_| ()))
        .join()
        .unwrap_or(Err(RealtimeError::Unsupported))
}

/// The calling thread's scheduling priority if it is on SCHED_FIFO, `None` otherwise.
pub fn current_fifo_priority() -> Option<i32> {
    imp::current_fifo_priority()
}

#[cfg(target_os = "linux")]
mod imp {
    use super::{Grant, RealtimeError};

    fn errno() -> i32 {
        std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
    }

    pub fn make_realtime(priority: i32, lock_memory: bool) -> Result<Grant, RealtimeError> {
        // SAFETY: plain queries of constants; no pointers.
        let (min, max) = unsafe {
            (
                libc::sched_get_priority_min(libc::SCHED_FIFO),
                libc::sched_get_priority_max(libc::SCHED_FIFO),
            )
        };
        if priority < min || priority > max {
            return Err(RealtimeError::PriorityOutOfRange { priority, min, max });
        }
        if lock_memory {
            let mut lim = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            // SAFETY: `lim` is a live local the call writes once; geteuid has no arguments.
            let (rc, euid) = unsafe {
                (
                    libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut lim),
                    libc::geteuid(),
                )
            };
            if rc != 0 {
                return Err(RealtimeError::Refused {
                    call: "getrlimit(RLIMIT_MEMLOCK)",
                    errno: errno(),
                });
            }
            if euid != 0 && lim.rlim_cur != libc::RLIM_INFINITY {
                // rlim_t is u64 on 64-bit Linux, u32 on some 32-bit targets.
                #[allow(clippy::unnecessary_cast)]
                let limit_bytes = lim.rlim_cur as u64;
                return Err(RealtimeError::MemoryLockLimited { limit_bytes });
            }
        }
        let mut old_policy: libc::c_int = 0;
        let mut old_param = libc::sched_param { sched_priority: 0 };
        // SAFETY: both out-pointers point at live locals the call writes once.
        let rc = unsafe {
            libc::pthread_getschedparam(libc::pthread_self(), &mut old_policy, &mut old_param)
        };
        if rc != 0 {
            return Err(RealtimeError::Refused {
                call: "pthread_getschedparam",
                errno: rc,
            });
        }
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: `pthread_self` is always valid for the calling thread; `param` is a live,
        // initialised struct for the duration of the call, which only reads it.
        let rc =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc != 0 {
            // pthread functions return the error number instead of setting errno.
            return Err(RealtimeError::Refused {
                call: "pthread_setschedparam(SCHED_FIFO)",
                errno: rc,
            });
        }
        if lock_memory {
            // SAFETY: no pointers; flags are the documented constants.
            let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
            if rc != 0 {
                let e = errno();
                // SAFETY: as above; `old_param` is what pthread_getschedparam wrote. Lowering a
                // thread's own priority back is always permitted.
                unsafe {
                    libc::pthread_setschedparam(libc::pthread_self(), old_policy, &old_param)
                };
                return Err(RealtimeError::Refused {
                    call: "mlockall",
                    errno: e,
                });
            }
        }
        Ok(Grant {
            priority,
            memory_locked: lock_memory,
        })
    }

    pub fn current_fifo_priority() -> Option<i32> {
        let mut policy: libc::c_int = 0;
        let mut param = libc::sched_param { sched_priority: 0 };
        // SAFETY: both out-pointers point at live locals the call writes once.
        let rc =
            unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
        (rc == 0 && policy == libc::SCHED_FIFO).then_some(param.sched_priority)
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    use super::{Grant, RealtimeError};

    pub fn make_realtime(_priority: i32, _lock_memory: bool) -> Result<Grant, RealtimeError> {
        Err(RealtimeError::Unsupported)
    }

    pub fn current_fifo_priority() -> Option<i32> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_priority_outside_fifos_range_is_refused_before_any_call() {
        // A thread inherits its creator's scheduler (the test may itself run under `chrt -f`).
        let inherited = current_fifo_priority();
        for p in [0, -1, 100, i32::MAX, i32::MIN] {
            // Each on a fresh thread so a grant elsewhere cannot leak into the check.
            let (r, now) =
                std::thread::spawn(move || (make_realtime(p, false), current_fifo_priority()))
                    .join()
                    .unwrap();
            assert!(
                matches!(r, Err(RealtimeError::PriorityOutOfRange { priority, .. }) if priority == p)
                    || r == Err(RealtimeError::Unsupported),
                "{p}: {r:?}"
            );
            assert_eq!(
                now, inherited,
                "{p}: the thread stayed on its old scheduler"
            );
        }
    }

    #[test]
    fn a_grant_is_what_the_kernel_reports_and_a_refusal_leaves_the_thread_as_it_was() {
        let inherited = current_fifo_priority();
        let (r, now) = std::thread::spawn(|| (make_realtime(5, false), current_fifo_priority()))
            .join()
            .unwrap();
        match r {
            Ok(g) => {
                assert_eq!(g.priority, 5);
                assert_eq!(now, Some(5));
            }
            Err(e) => {
                // Without the privilege (CI containers may lack CAP_SYS_NICE): a clear error.
                assert!(
                    matches!(e, RealtimeError::Refused { errno, .. } if errno != 0)
                        || e == RealtimeError::Unsupported,
                    "{e:?}"
                );
                assert!(e.to_string().contains("refused") || e == RealtimeError::Unsupported);
                assert_eq!(now, inherited);
                eprintln!("not granted here: {e}");
            }
        }
    }

    #[test]
    fn would_grant_asks_without_changing_the_caller() {
        let before = current_fifo_priority();
        let asked = would_grant(9);
        assert_eq!(current_fifo_priority(), before);
        let granted = std::thread::spawn(|| make_realtime(9, false).is_ok())
            .join()
            .unwrap();
        assert_eq!(asked.is_ok(), granted, "{asked:?}");
        assert!(matches!(
            would_grant(0),
            Err(RealtimeError::PriorityOutOfRange { .. } | RealtimeError::Unsupported)
        ));
    }

    #[test]
    fn the_memory_lock_refusal_says_how_to_fix_it() {
        let m = RealtimeError::MemoryLockLimited { limit_bytes: 65536 }.to_string();
        assert!(
            m.contains("64 kB") && m.contains("ulimit -l unlimited"),
            "{m}"
        );
    }

    #[test]
    fn a_thread_started_by_a_realtime_thread_inherits_fifo() {
        let r = std::thread::spawn(|| {
            make_realtime(3, false)
                .map(|_| std::thread::spawn(current_fifo_priority).join().unwrap())
        })
        .join()
        .unwrap();
        match r {
            Ok(child) => assert_eq!(child, Some(3)),
            Err(e) => eprintln!("not granted here: {e}"),
        }
    }
}
