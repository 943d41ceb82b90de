//! SIGINT, SIGTERM and SIGHUP. The first stops what the command computes, as an interrupt of its
//! runs (the flag of [`interrupt`]): a run ends at its next right-hand side with its results up
//! to then, which the command writes before it fails. A second signal, or one that comes when
//! nothing is computed, removes the temporary files being written (the files already in place
//! are whole), says so, and dies of the signal as the process would have without this.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// The interrupt flag every run of the command takes.
static INTERRUPT: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// The flag the first signal sets.
pub fn interrupt() -> Arc<AtomicBool> {
    INTERRUPT.get_or_init(|| Arc::new(AtomicBool::new(false))).clone()
}

/// Whether a signal has interrupted the command.
pub fn interrupted() -> bool {
    INTERRUPT.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

/// Handles the signals from a thread of its own.
pub fn install() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = match signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        Ok(s) => s,
        // Without it a signal still ends the process; the next command removes what it left.
        Err(e) => return log::warn!("cannot handle signals: {e}"),
    };
    std::thread::spawn(move || {
        for signal in signals.forever() {
            let name = signal_hook::low_level::signal_name(signal).unwrap_or("a signal");
            // A flag nobody asked for yet (the command computes nothing) is no way to stop it.
            let watched = INTERRUPT.get().is_some_and(|f| Arc::strong_count(f) > 1);
            if watched && !interrupt().swap(true, Ordering::Relaxed) {
                over_a_bar(&format!("interrupted by {name}: stopping, and writing what was computed"));
                continue;
            }
            grainsort::output::remove_temporaries();
            over_a_bar(&format!("interrupted by {name}; no partial file is left"));
            let _ = signal_hook::low_level::emulate_default_handler(signal);
            std::process::exit(128 + signal);
        }
    });
}

/// One line on stderr, over a progress bar on its line.
fn over_a_bar(message: &str) {
    if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        let _ = std::io::Write::write_all(&mut std::io::stderr(), b"\r\x1b[2K");
    }
    super::print::error(message);
}
