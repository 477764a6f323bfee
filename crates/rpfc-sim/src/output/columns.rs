//! The trace as columns of numbers: `trace.csv` for array front ends (NumPy, Arrow).
//!
//! Column `j` holds field `j` of [`TRACE_HEADER`] (`t`,
//! `alpha_ref`, `alpha`, ... `d3_hat`, same units), one value per control instant; where
//! `trace.csv`'s cell is empty (the `_hat` columns of a controller without an NDO) the
//! value is NaN. Every other number is the `f64` that `trace.csv` writes (it reads back to
//! the same bits).
//!
//! ```
//! use rpfc_sim::{closed_loop, controllers::ControllerKind, scenario::Scenario};
//! use rpfc_sim::output::columns::{TraceColumns, TRACE_COLUMNS};
//! let sc = Scenario::load("fig2").unwrap();
//! let mut cols = TraceColumns::with_capacity(sc.steps());
//! let mut c = ControllerKind::Pfc.build(&sc).unwrap();
//! let plant = sc.plant();
//! let mut noise = rpfc_sim::sensor::NoiseStream::new(1, 0);
//! closed_loop::simulate_into(&sc, &plant, &mut c, [0.0; 3], &mut noise, &mut cols);
//! let [t, .., d3_hat] = cols.into_columns();
//! assert_eq!((t.len(), TRACE_COLUMNS), (1000, 15));
//! assert!(d3_hat.iter().all(|v| v.is_nan())); // plain PFC has no NDO
//! ```

use crate::closed_loop::{Recorder, Sample};

/// The `trace.csv` header (a contract: users' scripts rely on it).
pub const TRACE_HEADER: &str = "t,alpha_ref,alpha,q,delta,u,alpha_meas,q_meas,delta_meas,d1,d2,d3,d1_hat,d2_hat,d3_hat";

/// The number of `trace.csv` columns.
pub const TRACE_COLUMNS: usize = 15;

/// The `trace.csv` column names, in order.
pub fn names() -> impl Iterator<Item = &'static str> {
    TRACE_HEADER.split(',')
}

/// One sample as a `trace.csv` row of numbers (NaN for an empty cell).
pub fn trace_row(s: &Sample) -> [f64; TRACE_COLUMNS] {
    let h = s.d_hat.unwrap_or([f64::NAN; 3]);
    [
        s.t,
        s.alpha_ref,
        s.x[0],
        s.x[1],
        s.x[2],
        s.u,
        s.meas[0],
        s.meas[1],
        s.meas[2],
        s.d[0],
        s.d[1],
        s.d[2],
        h[0],
        h[1],
        h[2],
    ]
}

/// A [`Recorder`] that keeps the trace as [`TRACE_COLUMNS`] columns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TraceColumns {
    columns: [Vec<f64>; TRACE_COLUMNS],
}

impl TraceColumns {
    /// Empty columns with room for `n` samples each.
    pub fn with_capacity(n: usize) -> Self {
        Self { columns: std::array::from_fn(|_| Vec::with_capacity(n)) }
    }

    /// Samples recorded.
    pub fn len(&self) -> usize {
        self.columns[0].len()
    }

    /// No sample recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The columns, in [`names`] order.
    pub fn into_columns(self) -> [Vec<f64>; TRACE_COLUMNS] {
        self.columns
    }
}

impl Recorder for TraceColumns {
    fn record(&mut self, s: &Sample) {
        for (col, v) in self.columns.iter_mut().zip(trace_row(s)) {
            col.push(v);
        }
    }
}
