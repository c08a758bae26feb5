//! Two lanes for one gradient step: the calling thread and one dedicated worker.
//!
//! A gradient step at the Navigation2D size lasts well under a millisecond and has three or
//! four places where two independent pieces of work (Q1 beside Q2, the policy on s beside
//! the policy on s') can run side by side. A thread pool whose idle workers go to sleep pays a
//! wake-up at each of them; this worker instead stays awake for a short while after each job
//! (spinning, then parking), so the next phase of the same step finds it ready. How long it
//! spins adapts: a wait that ended in parking (the learner was waiting for data, say) halves
//! the next spin, one that a job ended doubles it, so that a learner fed by actor processes
//! does not keep a core busy that the actors need. The caller, waiting for the worker's half,
//! spins only briefly and then parks too: a worker that lost its core to another process
//! finishes sooner when the caller gives its own up. With one lane everything runs on the
//! caller, in the same order, with the same results.

use std::cell::UnsafeCell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

use hiu_shared::nn::bf16::{self, Bf16Products};
use hiu_shared::nn::{float_mode, set_float_mode};

/// Bounds of how long the worker stays awake waiting for the next job before it parks.
const STAY_AWAKE_MAX: Duration = Duration::from_micros(300);
const STAY_AWAKE_MIN: Duration = Duration::from_micros(10);
/// How long the caller spins for the worker's half before it parks.
const CALLER_SPIN: Duration = Duration::from_micros(50);

type Job = dyn Fn() + Sync;

struct Shared {
    /// Incremented by the caller for each job posted.
    posted: AtomicU64,
    /// Set by the worker to the number of the job it has finished.
    finished: AtomicU64,
    /// The posted job; valid from `posted` until `finished` reaches it. Lifetime-erased: the
    /// caller waits for `finished` before the job's borrows end (see `join`).
    job: UnsafeCell<Option<*const Job>>,
    /// The thread that posted the job, to wake when it parked waiting; written with `job`.
    caller: UnsafeCell<Option<Thread>>,
    /// Set by the caller while it parks waiting for `finished`.
    caller_parked: AtomicBool,
    panicked: AtomicBool,
    shutdown: AtomicBool,
}

// SAFETY: `job` and `caller` are written only by the caller while the worker waits for
// `posted` to move, and read only by the worker between `posted` moving and `finished`
// catching up; the acquire/release pairs on those counters order the accesses.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

pub struct Lanes {
    worker: Option<(Arc<Shared>, JoinHandle<()>)>,
}

impl Lanes {
    /// One lane runs everything on the caller; two add a worker thread.
    pub fn new(lanes: usize) -> Self {
        if lanes < 2 {
            return Lanes { worker: None };
        }
        let shared = Arc::new(Shared {
            posted: AtomicU64::new(0),
            finished: AtomicU64::new(0),
            job: UnsafeCell::new(None),
            caller: UnsafeCell::new(None),
            caller_parked: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            shutdown: AtomicBool::new(false),
        });
        let worker_shared = Arc::clone(&shared);
        let handle = thread::Builder::new()
            .name("hiu-learner-lane".into())
            .spawn(move || worker_loop(&worker_shared))
            .expect("spawning the learner's second lane");
        Lanes {
            worker: Some((shared, handle)),
        }
    }

    pub fn count(&self) -> usize {
        1 + self.worker.is_some() as usize
    }

    /// Runs `a` on the caller and `b` on the worker (or both on the caller, `a` first, with one
    /// lane) and returns both results once both are done.
    pub fn join<A, B, RA, RB>(&self, a: A, b: B) -> (RA, RB)
    where
        A: FnOnce() -> RA,
        B: FnOnce() -> RB + Send,
        RB: Send,
    {
        let Some((shared, handle)) = &self.worker else {
            let ra = a();
            return (ra, b());
        };
        let b_slot = std::sync::Mutex::new(Some(b));
        let rb_slot = std::sync::Mutex::new(None);
        // The worker runs `b` in the caller's floating-point mode (subnormals flushed or not)
        // and product setting (precision, packed weights), so that results do not depend on
        // the lane count.
        let mode = float_mode();
        let products = bf16::thread_products();
        let job = || {
            set_float_mode(mode);
            // SAFETY: the caller's registrations outlive this join, which returns only after
            // the job (and this guard) ended.
            let _products = unsafe { Bf16Products::take_on(products) };
            let b = b_slot
                .lock()
                .expect("job slot")
                .take()
                .expect("job runs once");
            *rb_slot.lock().expect("result slot") = Some(b());
        };
        let job_ref: &(dyn Fn() + Sync + '_) = &job;
        let number = shared.posted.load(Ordering::Relaxed) + 1;
        // SAFETY: the worker is idle (it finished every earlier job, see `wait`), so nobody reads
        // the slot now. The pointer's lifetime is erased; `wait` below (also on unwind, via the
        // guard) keeps `job` and its borrows alive until the worker is done with it.
        unsafe {
            *shared.job.get() = Some(
                std::mem::transmute::<&(dyn Fn() + Sync + '_), &'static Job>(job_ref) as *const Job,
            );
            let caller = &mut *shared.caller.get();
            if caller.as_ref().map(Thread::id) != Some(thread::current().id()) {
                *caller = Some(thread::current());
            }
        }
        shared.posted.store(number, Ordering::Release);
        handle.thread().unpark();

        struct WaitOnDrop<'a>(&'a Shared, u64);
        impl Drop for WaitOnDrop<'_> {
            fn drop(&mut self) {
                wait(self.0, self.1);
            }
        }
        let guard = WaitOnDrop(shared, number);
        let ra = a();
        drop(guard);
        if shared.panicked.swap(false, Ordering::AcqRel) {
            panic!("the learner's second lane panicked");
        }
        let rb = rb_slot
            .into_inner()
            .expect("result slot")
            .expect("the worker ran the job");
        (ra, rb)
    }
}

/// Spins, then parks, until the worker has finished job `number`.
fn wait(shared: &Shared, number: u64) {
    let start = Instant::now();
    let mut spins = 0u32;
    while shared.finished.load(Ordering::Acquire) < number {
        spins += 1;
        if !spins.is_multiple_of(64) || start.elapsed() < CALLER_SPIN {
            std::hint::spin_loop();
            continue;
        }
        // SeqCst on both sides (here: flag then `finished`; the worker: `finished` then flag)
        // means that at least one of us sees the other's store: no wake-up is lost. A stale
        // wake-up only makes a later park return at once; the loop checks again.
        shared.caller_parked.store(true, Ordering::SeqCst);
        if shared.finished.load(Ordering::SeqCst) < number {
            thread::park_timeout(Duration::from_millis(10));
        }
        shared.caller_parked.store(false, Ordering::Relaxed);
    }
}

fn worker_loop(shared: &Shared) {
    let mut done = 0u64;
    let mut stay_awake = STAY_AWAKE_MAX;
    loop {
        let mut awake_since = Instant::now();
        let mut spins = 0u32;
        let mut parked = false;
        while shared.posted.load(Ordering::Acquire) == done {
            if shared.shutdown.load(Ordering::Acquire) {
                return;
            }
            spins += 1;
            if spins.is_multiple_of(64) && awake_since.elapsed() > stay_awake {
                // Parks until `join` or `drop` unparks it (a stale unpark just loops once).
                thread::park_timeout(Duration::from_millis(50));
                parked = true;
                awake_since = Instant::now();
            } else {
                std::hint::spin_loop();
            }
        }
        stay_awake = if parked {
            (stay_awake / 2).max(STAY_AWAKE_MIN)
        } else {
            (stay_awake * 2).min(STAY_AWAKE_MAX)
        };
        // SAFETY: `posted` moved past `done`, so the caller stored a job and waits for it.
        let job = unsafe { (*shared.job.get()).expect("a posted job") };
        // SAFETY: the caller keeps the job alive until `finished` reaches this number.
        let result = panic::catch_unwind(AssertUnwindSafe(|| unsafe { (*job)() }));
        if result.is_err() {
            shared.panicked.store(true, Ordering::Release);
        }
        // SAFETY: read before `finished` moves, while the caller cannot write it.
        let caller = unsafe { (*shared.caller.get()).clone() };
        done += 1;
        shared.finished.store(done, Ordering::SeqCst);
        if shared.caller_parked.load(Ordering::SeqCst) {
            if let Some(caller) = caller {
                caller.unpark();
            }
        }
    }
}

impl Drop for Lanes {
    fn drop(&mut self) {
        if let Some((shared, handle)) = self.worker.take() {
            shared.shutdown.store(true, Ordering::Release);
            handle.thread().unpark();
            let _ = handle.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_lanes_run_and_return_their_results_with_borrows() {
        for count in [1, 2] {
            let lanes = Lanes::new(count);
            let mut left = vec![0u64; 1000];
            let mut right = vec![0u64; 1000];
            for round in 0..200u64 {
                let (a, b) = lanes.join(
                    || {
                        left.iter_mut().for_each(|x| *x += round);
                        left[0]
                    },
                    || {
                        right.iter_mut().for_each(|x| *x += 2 * round);
                        right[999]
                    },
                );
                assert_eq!((a, b), ((0..=round).sum(), 2 * (0..=round).sum::<u64>()));
            }
            assert_eq!(lanes.count(), count);
        }
    }

    #[test]
    fn a_slow_worker_wakes_the_parked_caller_and_long_gaps_park_the_worker() {
        let lanes = Lanes::new(2);
        for round in 0..20u64 {
            // Longer than the caller's spin: it parks and must be woken by the worker.
            let (a, b) = lanes.join(
                || round,
                || {
                    thread::sleep(Duration::from_millis(1));
                    round * 3
                },
            );
            assert_eq!((a, b), (round, round * 3));
            // Longer than the worker's spin: it parks and must be woken by the next join.
            thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn a_panic_in_the_worker_reaches_the_caller_and_the_lanes_stay_usable() {
        let lanes = Lanes::new(2);
        let result = panic::catch_unwind(AssertUnwindSafe(|| {
            lanes.join(|| 1, || -> u32 { panic!("boom") })
        }));
        assert!(result.is_err());
        assert_eq!(lanes.join(|| 1, || 2), (1, 2));
    }
}
