//! Solving with the GIL released, while Ctrl-C still works.
//!
//! Python runs its signal handlers only in the main thread, and only when that thread holds
//! the GIL and asks (`PyErr_CheckSignals`). So the solve runs on a worker thread with the GIL
//! released, and the calling thread waits for it in slices of [`POLL`], taking the GIL between
//! slices to check for signals. A pending KeyboardInterrupt (or any exception a signal handler
//! raised) sets the interrupt flag that the library's integrators check at every right-hand
//! side ([`grainsort::Observer::interrupt`]), so the worker returns within one evaluation, and
//! the exception is raised in place of the result without waiting for it.
//!
//! Each Python thread has its own worker, started at its first solve (in a forked child, again at
//! its first solve there) and ended with it:
//! starting a thread per call cost 4 % of the default scene's run (the thread's start and its
//! cold allocator), a waiting worker under 1 % (measured interleaved, best of 300). A process
//! forked from one with a worker (`multiprocessing`'s "fork") inherits the queue but not the
//! thread, so the worker is remembered with the process it runs in, and a forked child starts
//! its own.

use grainsort::solver::Observer;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::any::Any;
use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, RecvTimeoutError, Sender};
use std::sync::Arc;
use std::time::Duration;

/// How long the caller waits for the worker between checks for signals: half the 0.1 s in
/// which an interrupt should arrive.
const POLL: Duration = Duration::from_millis(50);

/// The observer of a run that Ctrl-C may interrupt: it hands the library the flag.
pub struct Interrupt(pub Arc<AtomicBool>);

impl Observer for Interrupt {
    fn interrupt(&self) -> Option<Arc<AtomicBool>> {
        Some(self.0.clone())
    }
}

type Job = Box<dyn FnOnce() + Send>;

/// This thread's worker: the process that started it (see [`WORKER`]) and its jobs queue.
struct Worker {
    pid: u32,
    jobs: Sender<Job>,
}

impl Worker {
    /// A new worker, which runs jobs in turn until its queue is dropped with the thread; None
    /// when it could not be started.
    fn start() -> Option<Worker> {
        let (jobs, queue) = channel::<Job>();
        std::thread::Builder::new()
            .name("grainsort".into())
            .spawn(move || queue.into_iter().for_each(|job| job()))
            .ok()
            .map(|_| Worker { pid: std::process::id(), jobs })
    }

    /// Hands `job` to this thread's worker, starting one first where there is none in this
    /// process; false when none could be started.
    fn send(job: Job) -> bool {
        WORKER.with(|w| {
            let mut w = w.borrow_mut();
            // A process forked from one with a worker (multiprocessing's "fork" start method, the
            // default of a ProcessPoolExecutor on Linux before Python 3.14) inherits the queue
            // but not the thread: a job sent there would never run.
            if w.as_ref().is_none_or(|w| w.pid != std::process::id()) {
                if let Some(old) = w.take() {
                    // Left alone: its thread, in the parent, may have held the queue's lock at the fork.
                    std::mem::forget(old);
                }
                *w = Worker::start();
            }
            w.as_ref().is_some_and(|w| w.jobs.send(job).is_ok())
        })
    }
}

thread_local! {
    /// This thread's worker, started at its first solve in this process.
    static WORKER: RefCell<Option<Worker>> = const { RefCell::new(None) };
}

/// Runs `work` on this thread's worker with the GIL released, giving it the interrupt flag. A
/// signal's exception (KeyboardInterrupt) is returned instead of its result, and a panic
/// becomes a RuntimeError with the panic's message.
pub fn released<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce(Arc<AtomicBool>) -> T + Send + 'static,
) -> PyResult<T> {
    let flag = Arc::new(AtomicBool::new(false));
    let (done, finished) = channel();
    let job_flag = flag.clone();
    // The worker outlives a panic of `work`: it is caught here and sent back.
    let job: Job = Box::new(move || drop(done.send(catch_unwind(AssertUnwindSafe(|| work(job_flag))))));
    if !Worker::send(job) {
        return Err(PyRuntimeError::new_err("grainsort cannot start its solver thread"));
    }
    // The worker's result, or the signal's exception, which is raised at once: the worker
    // stops at its next right-hand side (a sweep's remaining scenes at their first), and
    // the thread's next solve waits for it in the queue.
    let result = py.detach(move || loop {
        match finished.recv_timeout(POLL) {
            Ok(result) => return Ok(Some(result)),
            Err(RecvTimeoutError::Disconnected) => return Ok(None),
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    flag.store(true, Ordering::Relaxed);
                    return Err(e);
                }
            }
        }
    })?;
    match result {
        Some(Ok(value)) => Ok(value),
        Some(Err(payload)) => Err(PyRuntimeError::new_err(format!("grainsort panicked: {}", panic_message(&*payload)))),
        None => Err(PyRuntimeError::new_err("grainsort's solver thread ended without a result")),
    }
}

/// The text of a panic's payload.
fn panic_message(payload: &(dyn Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(no message)")
}
