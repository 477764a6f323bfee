//! One Nelder-Mead start's cost function: a design's cost on the round's active set
//! through the [`Evaluator`], cached by value, within the search's budget, deadline and
//! stop flag (the worst cost, nothing evaluated, once one of them ends it).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use argmin::core::CostFunction;

use super::evaluate::Evaluator;
use super::{params, Design, Progress, INVALID};
use crate::batch::BatchError;
use crate::jobs::worst_case::Ended;

/// A round's designs, and their costs by value (the cache of repeated designs).
pub(super) type RoundDesigns = (Vec<Design>, BTreeMap<Vec<u64>, f64>);

/// One Nelder-Mead start's problem.
pub(super) struct Problem<'a> {
    pub(super) evaluator: &'a Evaluator<'a>,
    pub(super) round: usize,
    pub(super) start: usize,
    pub(super) budget: usize,
    pub(super) deadline: Option<Instant>,
    pub(super) stop: &'a AtomicBool,
    pub(super) progress: &'a Progress,
    /// The round's designs (and the cache of its values).
    pub(super) out: &'a Mutex<RoundDesigns>,
    pub(super) used: &'a Mutex<usize>,
    pub(super) ended: &'a Mutex<Option<Ended>>,
    pub(super) error: &'a Mutex<Option<BatchError>>,
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, w: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let values = params::design(&self.evaluator.tune.params, w);
        let key: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
        let mut out = self.out.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = out.1.get(&key) {
            return Ok(*c);
        }
        let mut used = self.used.lock().unwrap_or_else(|e| e.into_inner());
        let end = if self.stop.load(Ordering::Relaxed) {
            Some(Ended::Stopped)
        } else if self.deadline.is_some_and(|d| Instant::now() > d) {
            Some(Ended::Time)
        } else if *used >= self.budget {
            Some(Ended::Budget)
        } else {
            None
        };
        if let Some(e) = end {
            // as in the worst-case search: the worst cost, nothing evaluated or recorded
            *self.ended.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
            return Ok(INVALID);
        }
        match self.evaluator.design(self.round, self.start, values) {
            Ok(d) => {
                *used += 1;
                self.progress.evaluations.fetch_add(1, Ordering::Relaxed);
                self.progress.offer(d.cost);
                let c = d.cost;
                out.1.insert(key, c);
                out.0.push(d);
                Ok(c)
            }
            Err(e) => {
                *self.error.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
                *self.ended.lock().unwrap_or_else(|e| e.into_inner()) = Some(Ended::Stopped);
                Ok(INVALID)
            }
        }
    }
}
