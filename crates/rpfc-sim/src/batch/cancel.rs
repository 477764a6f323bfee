//! Batches that stop when asked: [`for_each_ordered`] with a stop flag, for front ends
//! that let a user interrupt a long batch (Ctrl-C in Python, a cancel button).
//!
//! Each job checks the flag before it starts, so once the flag is set every worker
//! finishes at most the run it is in and the rest of the chunk is skipped: the batch
//! returns within about one run's time. The results handed to the sink before the stop
//! are complete and in index order; what the batch computes never depends on the flag
//! unless it is set.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::{for_each_ordered, BatchError, Exec};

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unset_flag_runs_everything_and_a_set_one_nothing() {
        let exec = Exec { threads: Some(2), chunk: 3 };
        let mut seen = Vec::new();
        let end = for_each_ordered_until(&exec, [0, 10], &AtomicUsize::new(0), &AtomicBool::new(false), Ok, |i, _| {
            seen.push(i);
            Ok(())
        })
        .unwrap();
        assert_eq!((end, seen), (Completion::Finished, (0..10).collect::<Vec<_>>()));
        let end =
            for_each_ordered_until(&exec, [0, 10], &AtomicUsize::new(0), &AtomicBool::new(true), Ok, |_, _: usize| {
                panic!("nothing runs once stopped")
            })
            .unwrap();
        assert_eq!(end, Completion::Stopped { done: 0 });
    }
}
