//! Solving with the GIL released, while Ctrl-C still works.
//!
//! Python runs its signal handlers only in the main thread, and only when that thread holds
//! the GIL and asks (`PyErr_CheckSignals`). So the solve runs on a scoped worker thread with
//! the GIL released, and the calling thread waits for it in slices of [`POLL`], taking the
//! GIL between slices to check for signals. A pending KeyboardInterrupt (or any exception a
//! signal handler raised) sets the interrupt flag that the library's integrators check at
//! every right-hand side ([`grainsort::Observer::interrupt`]), so the worker returns within
//! one evaluation, and the exception is raised in place of the result.

use grainsort::solver::Observer;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::any::Any;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, RecvTimeoutError};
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

/// Runs `work` with the GIL released on a worker thread, giving it the interrupt flag; a
/// signal's exception (KeyboardInterrupt) is returned instead of its result, and a panic
/// becomes a RuntimeError with the panic's message.
pub fn released<T: Send>(py: Python<'_>, work: impl FnOnce(&Arc<AtomicBool>) -> T + Send) -> PyResult<T> {
    let flag = Arc::new(AtomicBool::new(false));
    let (joined, signal) = py.detach(|| {
        std::thread::scope(|s| {
            let (done, finished) = channel::<()>();
            let flag = &flag;
            let worker = s.spawn(move || {
                // Dropped on return or unwind alike, which wakes the caller.
                let _done = done;
                work(flag)
            });
            let mut signal = None;
            while let Err(RecvTimeoutError::Timeout) = finished.recv_timeout(POLL) {
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        flag.store(true, Ordering::Relaxed);
                        signal = Some(e);
                    }
                }
            }
            (worker.join(), signal)
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    joined.map_err(|payload| PyRuntimeError::new_err(format!("grainsort panicked: {}", panic_message(&*payload))))
}

/// The text of a panic's payload.
fn panic_message(payload: &(dyn Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(no message)")
}
