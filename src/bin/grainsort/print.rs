//! Printing that a closed pipe cannot break.
//!
//! `println!` panics when stdout is a pipe whose reader has gone (`grainsort run | head -1`).
//! Here the first failed write ends printing for the rest of the command, quietly: every
//! command writes its files before it prints, so nothing is lost. Any other error on stdout
//! is reported once the command is done ([`stdout_error`]).

use std::fmt;
use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

static CLOSED: AtomicBool = AtomicBool::new(false);
static ERROR: Mutex<Option<String>> = Mutex::new(None);

/// Prints a line on stdout, unless stdout has failed before.
pub fn line(args: fmt::Arguments) {
    if CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.write_all(b"\n")) {
        CLOSED.store(true, Ordering::Relaxed);
        if e.kind() != io::ErrorKind::BrokenPipe {
            *ERROR.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
        }
    }
}

/// The error that ended printing, unless it was the reader closing the pipe.
pub fn stdout_error() -> Option<String> {
    ERROR.lock().unwrap_or_else(|p| p.into_inner()).clone()
}

/// Prints `error: MESSAGE` on stderr; a closed stderr leaves nowhere to say more.
pub fn error(message: &str) {
    warning(&format!("error: {message}"));
}

/// Prints a line on stderr, which `eprintln!` would panic on when it is a closed pipe.
pub fn warning(line: &str) {
    let _ = writeln!(io::stderr(), "{line}");
}

/// `println!` that a closed stdout cannot break.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::print::line(format_args!($($arg)*))
    };
}
