//! Progress of long commands (campaign, reproduce): an `indicatif` bar (done / total,
//! rate, ETA) when stderr is a terminal; otherwise one plain line every 10 s, so that a
//! batch job's log shows it is alive without filling it.

use std::io::IsTerminal as _;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How often a log (not a terminal) gets a progress line.
pub const LOG_EVERY: Duration = Duration::from_secs(10);

/// Run `work` with a progress display of `total` `unit`s, fed by the counter `work`
/// receives (increment it as units finish).
pub fn with_progress<T>(what: &str, unit: &str, total: usize, work: impl FnOnce(&AtomicUsize) -> T) -> T {
    let counter = AtomicUsize::new(0);
    let done = AtomicBool::new(false);
    let terminal = std::io::stderr().is_terminal();
    std::thread::scope(|s| {
        s.spawn(|| {
            if terminal {
                bar(what, unit, total, &counter, &done);
            } else {
                log_lines(what, unit, total, &counter, &done);
            }
        });
        let out = work(&counter);
        done.store(true, Ordering::Relaxed);
        out
    })
}

fn bar(what: &str, unit: &str, total: usize, counter: &AtomicUsize, done: &AtomicBool) {
    let pb = indicatif::ProgressBar::new(total as u64);
    let unit_owned = unit.to_string();
    let style = indicatif::ProgressStyle::with_template(&format!(
        "{what} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{rate}}, ETA {{eta}})"
    ))
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
    .with_key("rate", move |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
        let _ = write!(w, "{:.1} {unit_owned}/s", state.per_sec());
    })
    .progress_chars("=> ");
    pb.set_style(style);
    while !done.load(Ordering::Relaxed) {
        pb.set_position(counter.load(Ordering::Relaxed) as u64);
        std::thread::sleep(Duration::from_millis(100));
    }
    pb.set_position(counter.load(Ordering::Relaxed) as u64);
    pb.finish_and_clear();
}

fn log_lines(what: &str, unit: &str, total: usize, counter: &AtomicUsize, done: &AtomicBool) {
    let start = Instant::now();
    let mut next = LOG_EVERY;
    while !done.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
        let elapsed = start.elapsed();
        if elapsed >= next {
            next += LOG_EVERY;
            let n = counter.load(Ordering::Relaxed);
            eprintln!("{}", line(what, unit, n, total, elapsed.as_secs_f64()));
        }
    }
}

/// One progress line for a log: `campaign: 1200/4000 runs (30 %), 85.0 runs/s, ETA 33 s`.
pub fn line(what: &str, unit: &str, n: usize, total: usize, elapsed_s: f64) -> String {
    let rate = if elapsed_s > 0.0 { n as f64 / elapsed_s } else { 0.0 };
    let pct = (100 * n).checked_div(total).unwrap_or(100);
    let eta = if rate > 0.0 { format!("{:.0} s", total.saturating_sub(n) as f64 / rate) } else { "-".into() };
    format!("{what}: {n}/{total} {unit} ({pct} %), {rate:.1} {unit}/s, ETA {eta}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn log_line() {
        assert_eq!(
            super::line("campaign", "runs", 1200, 4000, 10.0),
            "campaign: 1200/4000 runs (30 %), 120.0 runs/s, ETA 23 s"
        );
        assert_eq!(super::line("x", "runs", 0, 0, 0.0), "x: 0/0 runs (100 %), 0.0 runs/s, ETA -");
    }
}
