//! A progress bar on stderr by log τ, shown only for runs longer than about a second,
//! and never when stderr is not a terminal or with `--quiet`.

use grainsort::solver::{Observer, Stats};
use grainsort::Scene;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::time::{Duration, Instant};

const STEPS: u64 = 1000;

pub struct Bar {
    bar: ProgressBar,
    start: Instant,
    shown: bool,
    quiet: bool,
    log_end: f64,
}

impl Bar {
    pub fn new(scene: &Scene, quiet: bool) -> Self {
        let bar = ProgressBar::with_draw_target(Some(STEPS), ProgressDrawTarget::hidden());
        // A constant template: the fallback is never needed, and no panic is possible.
        let style = ProgressStyle::with_template("{bar:40} τ = {msg} [{elapsed}]");
        bar.set_style(style.unwrap_or_else(|_| ProgressStyle::default_bar()));
        Bar { bar, start: Instant::now(), shown: false, quiet, log_end: (1.0 + scene.expected_end()).ln() }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for Bar {
    fn advanced(&mut self, t: f64, stats: &Stats) {
        if !self.shown && !self.quiet && self.start.elapsed() > Duration::from_secs(1) {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
        self.bar.set_position(((1.0 + t).ln() / self.log_end * STEPS as f64) as u64);
        self.bar.set_message(format!("{t:.3e}, {} steps", stats.steps));
    }
}
