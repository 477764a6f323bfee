//! Every controller's complete internal state as a fixed-size vector, exported and
//! imported: a snapshot that can be restored (`import(export(c))` continues exactly as
//! `c` would, bit for bit), and the handle that lets the lab take exact numerical
//! Jacobians of the real `update` (perturb the state and the measurement, call `update`,
//! compare; rpfc-sim's `analysis::linearize`).
//!
//! What is in each vector (the [`StateEntry`] layouts, in order):
//!
//! | controller | entries |
//! |---|---|
//! | PFC | held command `u(k-1)` (auxiliary: read only on a fault) |
//! | PFC + NDO | held command `u(k-1)`, NDO `x(k-1)` (3), NDO `f(x(k-1))` (3), NDO `d_hat` (3) |
//! | SDRE | held command (auxiliary), gain `K` (3, auxiliary), Riccati solution `P` (9, row-major, auxiliary) |
//! | IOL + ESO | held command `u(k-1)`, ESO estimate in scaled coordinates `w` (4), prefilter `[r, r', r'']` (3) |
//! | PFC (+ NDO) with `model_delay = m Ts + θ > 0` | as above, then the commands `u(k-2) .. u(k-1-m-[θ>0])` (the held command `u(k-1)` then dynamic) |
//!
//! PFC re-aligns its internal model to the measurement every period (PAPER-NOTES), so it
//! has no model state; its coincidence-point weights are constants, not state.
//!
//! [`StateRole::Auxiliary`] marks memories the command does not depend on in normal
//! operation: the held command of PFC and SDRE (returned only when a measurement is not
//! finite), SDRE's last good gain (used only when a Riccati solve fails) and its last
//! Riccati solution (the warm start of the next solve: Newton-Kleinman converges to the
//! unique stabilizing solution from any stabilizing start, so the result does not depend
//! on it beyond the solver's tolerance). They are part of the snapshot but not states of
//! a linearization (their Jacobian columns are zero; rpfc-sim's tests check it).
//!
//! Not in the vector: parameters and precomputed constants, the fault counters of
//! [`Telemetry`](crate::Telemetry) (importing keeps the controller's own counters), and
//! the time of the last valid sample that PFC + NDO and IOL + ESO keep
//! ([`crate::observer::clock`]). A snapshot is time-free: it is not a dynamic state (the
//! loop's state is the same whatever the clock reads), and a linearization or a run
//! restarted at another time imports it and carries on. After an import the next
//! `update` counts as one control period after the last sample, whatever its `t`; so
//! `import(export(c))` continues exactly as `c` would at the regular rate. The
//! "started" flags (the NDO's first sample, the ESO's and the prefilter's
//! initialization) are implied: [`InternalState::export_state`] returns `None` before the
//! controller has completed the updates that set every memory, and
//! [`InternalState::import_state`] marks every memory as set.

use core::fmt;

/// Largest number of entries of a controller's state vector.
pub const MAX_STATE: usize = 24;

/// A controller's internal state: at most [`MAX_STATE`] numbers, on the stack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateVector {
    values: [f64; MAX_STATE],
    len: usize,
}

impl Default for StateVector {
    fn default() -> Self {
        Self { values: [0.0; MAX_STATE], len: 0 }
    }
}

impl StateVector {
    /// A copy of `values`, or `None` when there are more than [`MAX_STATE`].
    ///
    /// ```
    /// use rpfc_core::control::StateVector;
    /// let s = StateVector::from_slice(&[1.0, 2.0]).unwrap();
    /// assert_eq!(s.as_slice(), &[1.0, 2.0]);
    /// assert!(StateVector::from_slice(&[0.0; 25]).is_none());
    /// ```
    pub fn from_slice(values: &[f64]) -> Option<Self> {
        let mut s = Self::default();
        for &v in values {
            if !s.push(v) {
                return None;
            }
        }
        Some(s)
    }

    /// Append one value; `false` (nothing appended) when full.
    pub(crate) fn push(&mut self, v: f64) -> bool {
        match self.values.get_mut(self.len) {
            Some(slot) => {
                *slot = v;
                self.len += 1;
                true
            }
            None => false,
        }
    }

    /// Append every value; `false` when they did not all fit.
    pub(crate) fn extend(&mut self, values: &[f64]) -> bool {
        values.iter().all(|&v| self.push(v))
    }

    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        self.values.get(..self.len).unwrap_or(&[])
    }

    /// The values, mutable (to perturb one).
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        self.values.get_mut(..self.len).unwrap_or(&mut [])
    }

    /// The number of entries.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` when there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// What an entry of a state vector is to a linearization.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateRole {
    /// A memory the next command and state depend on in normal operation: a state of the
    /// linearized controller.
    Dynamic,
    /// Read only on a fault, or as the starting guess of an iteration whose converged
    /// result does not depend on it (see the module documentation): part of the snapshot,
    /// not a state of the linearization.
    Auxiliary,
}

/// One entry of a state vector: its name, unit and role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateEntry {
    /// A short name, e.g. `ndo.d_hat[1]`.
    pub name: &'static str,
    /// Its unit, e.g. `deg/s^2`.
    pub unit: &'static str,
    /// Its role.
    pub role: StateRole,
}

/// Shorthand for the layout tables.
pub(crate) const fn dynamic(name: &'static str, unit: &'static str) -> StateEntry {
    StateEntry { name, unit, role: StateRole::Dynamic }
}

/// Shorthand for the layout tables.
pub(crate) const fn auxiliary(name: &'static str, unit: &'static str) -> StateEntry {
    StateEntry { name, unit, role: StateRole::Auxiliary }
}

/// Why a state vector was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StateError {
    /// The vector has the wrong number of entries.
    Length {
        /// The controller's state length.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// An entry is NaN or infinite.
    NonFinite {
        /// Its index.
        index: usize,
    },
}

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Length { expected, found } => {
                write!(f, "state vector of {found} entries: expected {expected}")
            }
            Self::NonFinite { index } => write!(f, "state entry {index} is not finite"),
        }
    }
}

impl core::error::Error for StateError {}

/// Check that `state` has `expected` finite entries.
pub(crate) fn check(state: &[f64], expected: usize) -> Result<(), StateError> {
    if state.len() != expected {
        return Err(StateError::Length { expected, found: state.len() });
    }
    match state.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(StateError::NonFinite { index }),
        None => Ok(()),
    }
}

/// A controller whose complete internal state can be exported and imported.
///
/// ```
/// use rpfc_core::{Airframe, Controller, Measurement};
/// use rpfc_core::control::{InternalState, Pfc, PfcParams};
/// use rpfc_core::observer::NdoParams;
/// let r = |_t: f64| 5.0;
/// let mut a = Pfc::new(Airframe::default(), PfcParams::default(), Some(NdoParams::default())).unwrap();
/// a.update(0.0, &Measurement::default(), &r);
/// a.update(0.01, &Measurement { alpha: 0.1, q: 2.0, delta: -0.5 }, &r);
/// let snapshot = a.export_state().unwrap();
/// assert_eq!(snapshot.len(), a.state_layout().len());
/// let mut b = Pfc::new(Airframe::default(), PfcParams::default(), Some(NdoParams::default())).unwrap();
/// b.import_state(snapshot.as_slice()).unwrap();
/// let m = Measurement { alpha: 0.3, q: 3.0, delta: -0.9 };
/// assert_eq!(a.update(0.02, &m, &r).to_bits(), b.update(0.02, &m, &r).to_bits());
/// ```
pub trait InternalState {
    /// The entries of the state vector, in order.
    fn state_layout(&self) -> &'static [StateEntry];
    /// The state, or `None` while a memory is not yet set (before the first updates).
    fn export_state(&self) -> Option<StateVector>;
    /// Set the state (every memory marked as set; fault counters kept).
    fn import_state(&mut self, state: &[f64]) -> Result<(), StateError>;
}
