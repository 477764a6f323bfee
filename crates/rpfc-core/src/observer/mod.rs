//! Observers (estimators): the nonlinear disturbance observer of the paper.

pub mod ndo;

pub use ndo::{Ndo, NdoParams};
