//! What a running tuning shows: read by a progress display while [`super::tune`] runs.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

/// What a running tuning shows (read by a progress display).
#[derive(Debug, Default)]
pub struct Progress {
    /// Designs evaluated.
    pub evaluations: AtomicUsize,
    /// The round (1-based; 0 before the first).
    pub round: AtomicUsize,
    /// The best cost so far (`f64` bits; 0 bits: none yet).
    pub best_cost: AtomicU64,
    /// Full verifications under way: the evaluations done.
    pub verifying: AtomicUsize,
    /// Whether a verification is running.
    pub in_verification: AtomicBool,
}

impl Progress {
    /// The best cost so far, if any.
    pub fn best(&self) -> Option<f64> {
        let b = self.best_cost.load(Ordering::Relaxed);
        (b != 0).then(|| f64::from_bits(b))
    }
    pub(super) fn offer(&self, cost: f64) {
        if self.best().is_none_or(|b| cost < b) {
            self.best_cost.store(cost.to_bits(), Ordering::Relaxed);
        }
    }
}

impl Progress {
    /// Back to the state before a tuning (the next point of a schedule).
    pub fn reset(&self) {
        self.evaluations.store(0, Ordering::Relaxed);
        self.round.store(0, Ordering::Relaxed);
        self.best_cost.store(0, Ordering::Relaxed);
        self.verifying.store(0, Ordering::Relaxed);
        self.in_verification.store(false, Ordering::Relaxed);
    }
}
