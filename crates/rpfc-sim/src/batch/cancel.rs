//! Batches that stop when asked: [`for_each_ordered`] with a stop flag, for front ends
//! that let a user interrupt a long batch (Ctrl-C in Python, a cancel button).
//!
//! Each job checks the flag before it starts, so once the flag is set every worker
//! finishes at most the run it is in and the rest of the chunk is skipped: the batch
//! returns within about one run's time. The results handed to the sink before the stop
//! are complete and in index order; what the batch computes never depends on the flag
//! unless it is set.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::{for_each_ordered, BatchError, Exec, RunRecord};
use crate::campaign::Campaign;

/// How a stoppable batch ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Completion {
    /// Every index was run and handed to the sink.
    Finished,
    /// `stop` was set: the sink got the first `done` indices only.
    Stopped {
        /// Indices handed to the sink.
        done: usize,
    },
}

/// The marker of the error that carries a stop out of [`for_each_ordered`].
const STOPPED: &str = "\u{0}stopped";

/// [`for_each_ordered`] that stops soon after `stop` is set (see the module docs).
///
/// ```
/// use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
/// use rpfc_sim::batch::{cancel::{for_each_ordered_until, Completion}, Exec};
/// let stop = AtomicBool::new(false);
/// let mut seen = Vec::new();
/// let exec = Exec { threads: Some(1), chunk: 4 };
/// let end = for_each_ordered_until(&exec, [0, 100], &AtomicUsize::new(0), &stop, |i| Ok(i), |i, _| {
///     seen.push(i);
///     if i == 9 {
///         stop.store(true, Ordering::Relaxed);
///     }
///     Ok(())
/// })
/// .unwrap();
/// assert_eq!(end, Completion::Stopped { done: 10 });
/// assert_eq!(seen, (0..10).collect::<Vec<_>>());
/// ```
pub fn for_each_ordered_until<T: Send>(
    exec: &Exec,
    range: [usize; 2],
    progress: &AtomicUsize,
    stop: &AtomicBool,
    job: impl Fn(usize) -> Result<T, BatchError> + Sync,
    mut sink: impl FnMut(usize, T) -> Result<(), BatchError>,
) -> Result<Completion, BatchError> {
    let mut done = 0;
    let result = for_each_ordered(
        exec,
        range,
        progress,
        |i| if stop.load(Ordering::Relaxed) { Ok(None) } else { job(i).map(Some) },
        |i, r| match r {
            Some(v) if !stop.load(Ordering::Relaxed) => {
                sink(i, v)?;
                done += 1;
                Ok(())
            }
            _ => Err(BatchError::Invalid { field: STOPPED.into(), value: String::new(), expected: String::new() }),
        },
    );
    match result {
        Ok(()) => Ok(Completion::Finished),
        Err(BatchError::Invalid { field, .. }) if field == STOPPED => Ok(Completion::Stopped { done }),
        Err(e) => Err(e),
    }
}

impl Campaign {
    /// [`Campaign::run`] on `exec` that stops soon after `stop` is set: `Ok(None)` when
    /// stopped (the partial rows are dropped), else every row in run order, the same rows
    /// as [`Campaign::run`].
    pub fn run_until(
        &self,
        exec: &Exec,
        progress: &AtomicUsize,
        stop: &AtomicBool,
    ) -> Result<Option<Vec<RunRecord>>, BatchError> {
        self.validate()?;
        let [first, end] = self.range();
        let mut out = Vec::with_capacity((end - first) * self.controllers.len());
        let completion = for_each_ordered_until(
            exec,
            [first, end],
            progress,
            stop,
            |i| self.run_one(i),
            |_, rows| {
                out.extend(rows);
                Ok(())
            },
        )?;
        Ok(match completion {
            Completion::Finished => Some(out),
            Completion::Stopped { .. } => None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::{Distribution, Mode};
    use crate::controllers::ControllerKind;
    use crate::scenario::Scenario;

    fn campaign(samples: usize) -> Campaign {
        Campaign {
            scenario: Scenario::load("fig4").unwrap(),
            seed: 3,
            mode: Mode::MonteCarlo { samples, distribution: Distribution::Uniform },
            controllers: vec![ControllerKind::Pfc, ControllerKind::PfcNdo],
            shard: None,
            equal_noise: false,
            vary: Vec::new(),
        }
    }

    #[test]
    fn unstopped_runs_equal_run() {
        let c = campaign(6);
        let stop = AtomicBool::new(false);
        let exec = Exec { threads: Some(2), chunk: 4 };
        let rows = c.run_until(&exec, &AtomicUsize::new(0), &stop).unwrap().unwrap();
        assert_eq!(rows, c.run(Some(1), &AtomicUsize::new(0)).unwrap());
    }

    #[test]
    fn a_stop_ends_the_batch_within_a_run() {
        let c = campaign(10_000);
        let stop = AtomicBool::new(false);
        let progress = AtomicUsize::new(0);
        let exec = Exec { threads: Some(2), chunk: 4096 };
        let start = std::time::Instant::now();
        let result = std::thread::scope(|s| {
            let h = s.spawn(|| c.run_until(&exec, &progress, &stop));
            while progress.load(Ordering::Relaxed) < 4 {
                std::thread::yield_now();
            }
            stop.store(true, Ordering::Relaxed);
            h.join().unwrap()
        });
        assert_eq!(result.unwrap(), None);
        // 10 000 runs of two controllers take tens of seconds; the stop came after 4
        assert!(start.elapsed().as_secs_f64() < 5.0, "{:?}", start.elapsed());
        // a bad setting is still an error, not a stop
        let mut bad = campaign(0);
        bad.controllers.clear();
        assert!(bad.run_until(&exec, &progress, &AtomicBool::new(true)).is_err());
    }
}
