//! The second core for an update round: one persistent helper thread that
//! runs one closure while the caller runs another, as `rayon::join` does.
//!
//! Why not `std::thread::scope` or rayon (issue 14, item 7, measured on the
//! 2-core machine with joins of two 0.4 or 0.8 ms halves and a short serial
//! step between them, as in a round): a scope spawns a thread per join,
//! about 120 to 480 µs each; rayon's worker (`in_place_scope` on a 1-thread
//! pool, or `install` + `join` on 2) sleeps as soon as its job is done, so
//! each phase pays a wake-up, about 90 to 150 µs a join; this helper, which
//! spins for `SPIN` before it parks, costs about 10 to 50 µs, and the update
//! bench's rounds on 2 threads were slower with either. A persistent thread
//! cannot run a closure that borrows the caller's stack without erasing that
//! borrow's lifetime, as scoped threads and rayon also do inside: the one
//! `transmute` below, whose safety `join` upholds.

use std::fmt;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long a waiting thread spins before it sleeps: longer than the
/// serial steps between two phases of a round (gradient sum, Adam, soft
/// updates), far shorter than the environment steps between two rounds.
const SPIN: Duration = Duration::from_micros(100);

const IDLE: u32 = 0;
const POSTED: u32 = 1;
const DONE: u32 = 2;
const EXIT: u32 = 3;

/// A posted closure, its lifetime erased, and the thread to wake when it is done.
struct Job {
    run: *mut (dyn FnMut() + Send + 'static),
    caller: Thread,
}

// SAFETY: the closure is `Send` (the bound is part of the pointee type),
// and the pointer is dereferenced only by the helper, only while the
// `join` that posted it is waiting for it (see `join`).
unsafe impl Send for Job {}

struct Shared {
    state: AtomicU32,
    job: Mutex<Option<Job>>,
}

struct Worker {
    shared: Arc<Shared>,
    thread: Thread,
    handle: Option<JoinHandle<()>>,
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Only `join` posts, and it returns after DONE: the helper is idle here.
        self.shared.state.store(EXIT, Ordering::Release);
        self.thread.unpark();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[derive(Default)]
enum State {
    #[default]
    NotStarted,
    Running(Worker),
    /// The helper could not be spawned: `join` runs both closures itself.
    Unavailable,
}

/// The calling thread plus one helper thread, started at the first
/// `join` and ended when this is dropped. A clone starts its own.
#[derive(Default)]
pub(super) struct Pair {
    state: State,
}

impl Clone for Pair {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl fmt::Debug for Pair {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Pair")
            .field("running", &matches!(self.state, State::Running(_)))
            .finish()
    }
}

/// Waits until `state` is no longer `busy`: spins for `SPIN`, then
/// parks. With `helper`, panics if that thread has ended (it never
/// does while a job is posted: jobs catch their panics).
fn wait(state: &AtomicU32, busy: impl Fn(u32) -> bool, helper: Option<&JoinHandle<()>>) -> u32 {
    let t0 = Instant::now();
    loop {
        for _ in 0..64 {
            let s = state.load(Ordering::Acquire);
            if !busy(s) {
                return s;
            }
            std::hint::spin_loop();
        }
        if t0.elapsed() >= SPIN {
            match helper {
                Some(h) => {
                    assert!(!h.is_finished(), "the update helper thread ended");
                    thread::park_timeout(Duration::from_millis(10));
                }
                None => thread::park(),
            }
        }
    }
}

fn work(shared: &Shared) {
    loop {
        if wait(&shared.state, |s| s == IDLE || s == DONE, None) == EXIT {
            return;
        }
        let job = shared
            .job
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
            .expect("a posted job");
        // SAFETY: `join` posted a pointer to its live closure and does
        // not return or unwind before it sees DONE, stored only below,
        // after the call. The closure catches its own panics.
        unsafe { (*job.run)() };
        shared.state.store(DONE, Ordering::Release);
        job.caller.unpark();
    }
}

impl Pair {
    fn worker(&mut self) -> Option<&Worker> {
        if matches!(self.state, State::NotStarted) {
            let shared = Arc::new(Shared {
                state: AtomicU32::new(IDLE),
                job: Mutex::new(None),
            });
            let theirs = Arc::clone(&shared);
            self.state = match thread::Builder::new()
                .name("maddpg-update".into())
                .spawn(move || work(&theirs))
            {
                Ok(handle) => State::Running(Worker {
                    shared,
                    thread: handle.thread().clone(),
                    handle: Some(handle),
                }),
                Err(_) => State::Unavailable,
            };
        }
        match &self.state {
            State::Running(w) => Some(w),
            _ => None,
        }
    }

    /// Runs `a` on this thread and `b` on the helper at the same time;
    /// returns when both are done, re-raising a panic of either.
    pub(super) fn join(&mut self, a: impl FnOnce(), b: impl FnOnce() + Send) {
        let Some(w) = self.worker() else {
            a();
            b();
            return;
        };
        let mut b = Some(b);
        let mut b_out = None;
        let mut run = || {
            if let Some(b) = b.take() {
                b_out = Some(panic::catch_unwind(AssertUnwindSafe(b)));
            }
        };
        let run: *mut (dyn FnMut() + Send + '_) = &mut run;
        // SAFETY: only the lifetime changes. The helper calls `run`
        // only between POSTED and DONE, and this function waits for
        // DONE before `run` goes out of scope, also if `a` panics
        // (caught), and the helper cannot end without storing DONE
        // while a job is posted.
        let run: *mut (dyn FnMut() + Send + 'static) = unsafe { std::mem::transmute(run) };
        *w.shared.job.lock().unwrap_or_else(PoisonError::into_inner) = Some(Job {
            run,
            caller: thread::current(),
        });
        w.shared.state.store(POSTED, Ordering::Release);
        w.thread.unpark();
        let a_out = panic::catch_unwind(AssertUnwindSafe(a));
        wait(&w.shared.state, |s| s == POSTED, w.handle.as_ref());
        w.shared.state.store(IDLE, Ordering::Relaxed);
        if let Err(p) = a_out {
            panic::resume_unwind(p);
        }
        match b_out {
            Some(Ok(())) => {}
            Some(Err(p)) => panic::resume_unwind(p),
            None => unreachable!("the helper ran the job before DONE"),
        }
    }
}
