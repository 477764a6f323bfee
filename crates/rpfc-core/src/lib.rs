//! # rpfc-core: what flies
//!
//! The flight-ready part of rpfc, the robust predictive functional control (PFC) pitch
//! autopilot of "Robust Predictive Functional Control for Flight Vehicles Based on
//! Nonlinear Disturbance Observer", and the baselines it is compared with.
//!
//! * `#![no_std]`, no heap: every type is a fixed-size value on the stack.
//! * No panics on any input: numerical failure is returned as `Option`/`Result`, and a
//!   controller given non-finite measurements returns a finite command (its last one).
//! * Every iteration is bounded by a compile-time or configured maximum.
//!
//! Units are the paper's: angles in degrees, rates in deg/s, time in seconds, airframe
//! constants in SI. State `x = [alpha, q, delta]`, command `u` (deg).
//!
//! Modules:
//! * [`airframe`]: Table 1, `f1, b1, f2, b2` (eq 2), the SDC form (eqs 4-6), the nominal
//!   `f(x), g(x)` (eq 23).
//! * [`linalg`]: matrix exponential, zero-order-hold discretization (eq 8, corrected).
//! * [`observer`]: the nonlinear disturbance observer (eqs 22-25).
//! * [`control`]: the `Controller` trait and PFC / PFC + NDO (eqs 9-21).
//! * [`schedule`]: gain scheduling on the told flight condition (air data), tables over Mach.
#![no_std]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]
// `!(x > 0.0)` is used on purpose: unlike `x <= 0.0` it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub use nalgebra;

pub mod airframe;
pub mod atmosphere;
pub mod control;
mod error;
pub mod linalg;
pub mod math;
pub mod observer;
pub mod schedule;

pub use airframe::{Airframe, AirframeParams};
pub use control::{Controller, Measurement, Reference, Telemetry};

/// 3-vector of the state or of the lumped disturbance `[alpha, q, delta]`.
pub type Vector3 = nalgebra::SVector<f64, 3>;
/// 3x3 matrix (SDC matrix `A(x)`, its discretization `G`, `N`).
pub type Matrix3 = nalgebra::SMatrix<f64, 3, 3>;
/// 1x3 row vector (output matrix `C`, gains).
pub type RowVector3 = nalgebra::RowSVector<f64, 3>;
