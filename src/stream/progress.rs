//! Progress on stderr: a progress bar when stderr is a terminal, periodic
//! `tracing` lines otherwise. Never writes to stdout.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Reports frames done and their rate.
pub struct Progress {
    bar: Option<ProgressBar>,
    start: Instant,
    last_log: Instant,
    done: u64,
    errors: u64,
}

impl Progress {
    /// A bar when stderr is a terminal and `enabled`; log lines every few
    /// seconds otherwise. `total` is the frame count when known.
    pub fn new(total: Option<u64>, enabled: bool) -> Self {
        let bar = (enabled && std::io::stderr().is_terminal()).then(|| {
            let (bar, template) = match total {
                Some(n) => (
                    ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr()),
                    "[{elapsed_precise}] {bar:30} {pos}/{len} frames  {msg}",
                ),
                None => (
                    ProgressBar::new_spinner(),
                    "{spinner} [{elapsed_precise}] {pos} frames  {msg}",
                ),
            };
            let style = ProgressStyle::with_template(template)
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            bar.enable_steady_tick(Duration::from_millis(200));
            bar
        });
        Progress {
            bar,
            start: Instant::now(),
            last_log: Instant::now(),
            done: 0,
            errors: 0,
        }
    }

    /// Records one finished frame; `latency` is the time from its arrival to
    /// its event.
    pub fn frame_done(&mut self, failed: bool, latency: Option<Duration>) {
        self.done += 1;
        self.errors += failed as u64;
        let rate = self.done as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        if let Some(bar) = &self.bar {
            bar.inc(1);
            let lat = latency.map_or(String::new(), |l| {
                format!("  latency {:.0} ms", l.as_secs_f64() * 1e3)
            });
            bar.set_message(format!("{rate:.1} frames/s  {} errors{lat}", self.errors));
        } else if self.last_log.elapsed() >= Duration::from_secs(2) {
            self.last_log = Instant::now();
            tracing::info!(
                frames = self.done,
                errors = self.errors,
                fps = format!("{rate:.1}"),
                "progress"
            );
        }
    }

    /// Replaces the bar by a closing line: frames, errors, time and rate.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
            let seconds = self.start.elapsed().as_secs_f64();
            eprintln!(
                "{} frames ({} errors) in {seconds:.1} s, {:.1} frames/s",
                self.done,
                self.errors,
                self.done as f64 / seconds.max(1e-9)
            );
        }
    }
}
