//! # rpfc-sim: the lab
//!
//! Everything around the flight-ready core ([`rpfc_core`]) that a simulation study needs:
//! the truth plant with the paper's uncertainties, disturbances and servo limits
//! ([`plant`]), seeded measurement noise ([`sensor`]), reference signals ([`mod@reference`]),
//! validated TOML scenarios and the built-in presets ([`scenario`]), the closed loop
//! ([`closed_loop`]), the metrics of PAPER-NOTES ([`metrics`]), the output files
//! ([`output`]), and many runs at once: the batch engine ([`batch`]) and its front ends,
//! campaigns ([`campaign`]) and flight envelopes ([`envelope`]).
//!
//! ```
//! use rpfc_sim::{scenario::Scenario, controllers::ControllerKind, closed_loop, metrics};
//! let sc = Scenario::load("fig2").unwrap();
//! let run = closed_loop::run(&sc, ControllerKind::PfcNdo, sc.seed).unwrap();
//! let m = metrics::compute(&sc, "pfc-ndo", sc.seed, &run);
//! assert!(!m.diverged);
//! ```
#![deny(missing_docs)]

pub mod analysis;
pub mod batch;
pub mod campaign;
pub mod closed_loop;
pub mod compare;
pub mod controllers;
pub mod envelope;
pub mod flight;
pub mod hardware;
pub mod metrics;
pub mod plant;
pub mod reference;
pub mod report;
pub mod scenario;
pub mod sensor;
pub mod timing;

pub use analysis::condition;
pub use report::output;
pub use rpfc_core;
