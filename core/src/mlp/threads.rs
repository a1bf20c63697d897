//! Feature `threads` (std): the first, largest layer of a network split across two threads.
//!
//! A [`Worker`] is one persistent helper thread. [`Split`] wraps a [`Linear`] layer: on each call
//! the caller posts the upper half of the output rows to the worker, computes the lower half
//! itself and waits for the worker, so no thread is spawned per tick. The handoff is a sequence
//! number in an atomic; the worker spins on it for a while after each job (a tick's layers follow
//! each other within microseconds) and then parks, so an idle controller does not burn a core
//! between 50 Hz ticks (the first layer of a tick after a park pays one futex wake-up).
//! If another thread is already using the worker, the caller simply computes all rows itself.

use super::{check_input_len, Layer, Linear, MlpError, Storage};
use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long the worker spins for the next job before parking.
pub const SPIN: Duration = Duration::from_micros(200);

/// A job: a type-erased `&(dyn Fn() + Sync)` valid until the caller sees `done == seq`.
type JobPtr = *const (dyn Fn() + Sync + 'static);

struct Shared {
    /// Incremented by the caller to post a job.
    seq: AtomicU64,
    /// Set to the job's `seq` by the worker when it has finished it.
    done: AtomicU64,
    job: UnsafeCell<Option<JobPtr>>,
    sleeping: AtomicBool,
    stop: AtomicBool,
    /// Held by the caller posting a job (one caller at a time).
    busy: AtomicBool,
}

// SAFETY: `job` is written only by the caller holding `busy` before it publishes `seq`
// (Release) and read by the worker after it observes that `seq` (Acquire); the caller does not
// touch it again until the worker publishes `done` (Release/Acquire).
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

/// One persistent helper thread for [`Split`] layers.
pub struct Worker {
    shared: Arc<Shared>,
    thread: Thread,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts the helper thread.
    pub fn new() -> std::io::Result<Worker> {
        let shared = Arc::new(Shared {
            seq: AtomicU64::new(0),
            done: AtomicU64::new(0),
            job: UnsafeCell::new(None),
            sleeping: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            busy: AtomicBool::new(false),
        });
        let s = Arc::clone(&shared);
        let handle = thread::Builder::new()
            .name("wtw-mlp-worker".into())
            .spawn(move || worker_loop(&s))?;
        Ok(Worker {
            thread: handle.thread().clone(),
            shared,
            handle: Some(handle),
        })
    }

    /// Runs `helper` on the worker and `mine` on this thread, returning when both are done.
    /// Runs both here if the worker is in use by another thread.
    pub fn join<A: FnOnce(), B: Fn() + Sync>(&self, mine: A, helper: B) {
        let s = &*self.shared;
        if s.busy
            .compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            mine();
            helper();
            return;
        }
        let job: &(dyn Fn() + Sync) = &helper;
        // SAFETY: only the lifetime is erased; this function does not return before the worker
        // has finished with the pointer (the wait below), and nothing in between can unwind
        // past it except `mine`, which is guarded by `Wait`.
        let job: JobPtr = unsafe { core::mem::transmute(job) };
        // SAFETY: we hold `busy`, and the worker is idle (done == seq), see `Shared`.
        unsafe { *s.job.get() = Some(job) };
        let seq = s.seq.load(Ordering::Relaxed) + 1;
        s.seq.store(seq, Ordering::SeqCst);
        if s.sleeping.load(Ordering::SeqCst) {
            self.thread.unpark();
        }
        // Waits for the worker even if `mine` unwinds (the job borrows this frame).
        struct Wait<'s>(&'s Shared, u64);
        impl Drop for Wait<'_> {
            fn drop(&mut self) {
                // Spins, yielding the core now and then: where both threads are SCHED_FIFO at one
                // priority (`wtw-go1 run --rt-priority`) and only one core is free, a pure spin
                // would never let the worker run.
                let mut spins = 0u32;
                while self.0.done.load(Ordering::Acquire) != self.1 {
                    spins = spins.wrapping_add(1);
                    if spins.is_multiple_of(1024) {
                        thread::yield_now();
                    }
                    core::hint::spin_loop();
                }
                self.0.busy.store(false, Ordering::Release);
            }
        }
        let _wait = Wait(s, seq);
        mine();
    }
}

fn worker_loop(s: &Shared) {
    let mut last = 0u64;
    loop {
        let mut since = Instant::now();
        let mut spins = 0u32;
        let seq = loop {
            let seq = s.seq.load(Ordering::Acquire);
            if seq != last {
                break seq;
            }
            if s.stop.load(Ordering::Acquire) {
                return;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(1024) && since.elapsed() > SPIN {
                s.sleeping.store(true, Ordering::SeqCst);
                if s.seq.load(Ordering::SeqCst) == last && !s.stop.load(Ordering::SeqCst) {
                    thread::park();
                }
                s.sleeping.store(false, Ordering::SeqCst);
                since = Instant::now();
            }
            core::hint::spin_loop();
        };
        // SAFETY: the caller wrote `job` before publishing `seq` (observed with Acquire) and
        // keeps it alive until `done == seq`.
        if let Some(job) = unsafe { *s.job.get() } {
            // A panicking job must still release the caller; the kernels do not panic.
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe { (*job)() }));
            let _ = r;
        }
        last = seq;
        s.done.store(seq, Ordering::Release);
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.thread.unpark();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl core::fmt::Debug for Worker {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Worker")
    }
}

/// A [`Linear`] layer whose output rows are split between the caller and a [`Worker`]
/// (the worker takes rows `OUT/2 rounded to 8 .. OUT`).
#[derive(Clone, Copy, Debug)]
pub struct Split<'w, L> {
    pub layer: L,
    pub worker: &'w Worker,
}

struct SendPtr(*mut f32, usize);
// SAFETY: points into the caller's output array, written only by the worker and only for the
// rows the caller does not touch, while the caller waits (see `Worker::join`).
unsafe impl Sync for SendPtr {}

impl SendPtr {
    /// SAFETY: at most one live slice at a time, and the pointee outlives it.
    #[allow(clippy::mut_from_ref)]
    unsafe fn slice(&self) -> &mut [f32] {
        // SAFETY: as this function requires.
        unsafe { core::slice::from_raw_parts_mut(self.0, self.1) }
    }
}

impl<'a, const IN: usize, const OUT: usize, W: Storage + Sync> Layer<IN, OUT>
    for Split<'_, Linear<'a, IN, OUT, W>>
{
    fn warm(&self) {
        self.layer.warm()
    }

    fn forward_split(
        &self,
        head: &[f32],
        tail: &[f32],
        y: &mut [f32; OUT],
    ) -> Result<(), MlpError> {
        check_input_len(IN, head, tail)?;
        // Split on a multiple of 8 rows (the kernels' block).
        let mid = (OUT / 2).div_ceil(8) * 8;
        let mid = mid.min(OUT);
        let (lo, hi) = y.split_at_mut(mid);
        let hi = SendPtr(hi.as_mut_ptr(), hi.len());
        let layer = &self.layer;
        self.worker.join(
            || layer.forward_rows(head, tail, 0, lo),
            || {
                // SAFETY: see `SendPtr`; the range is the disjoint upper part of `y`.
                let hi = unsafe { hi.slice() };
                layer.forward_rows(head, tail, mid, hi)
            },
        );
        Ok(())
    }
}
