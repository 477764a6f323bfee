//! # rpfc-sim: the lab
//!
//! Everything around the flight-ready core ([`rpfc_core`]) that a simulation study needs,
//! in layers from the ground up; a file imports only its own layer and the ones below
//! (each folder's `mod.rs` says what it may import):
//!
//! 1. bottom helpers: [`text`] (escaping, Markdown cells), [`de`] (exact serde readers);
//! 2. the world: the truth plant with the paper's uncertainties, disturbances and servo
//!    limits ([`plant`]), seeded measurement noise ([`sensor`]), reference signals
//!    ([`mod@reference`]), hardware realism and the flight condition ([`hardware`]);
//! 3. validated TOML scenarios and the built-in presets ([`scenario`]), which build the
//!    world's types, and the controllers they configure ([`controllers`]);
//! 4. the closed loop ([`closed_loop`]);
//! 5. what a run measures: the metrics of PAPER-NOTES ([`metrics`]), comparisons
//!    ([`compare`]), timing ([`timing`]), and THE one function that assembles a run
//!    (controller, noise, plant, online metrics) and flies it ([`run`]), which every job calls;
//! 6. output directories and trace writers ([`output`]), pure linear analysis
//!    ([`analysis`]), requirements and their one checker ([`requirements`]), the one batch
//!    engine ([`batch`]);
//! 7. every figure ([`plot`]);
//! 8. one module per command, what the CLI and Python call ([`jobs`]): fly, replot,
//!    campaigns, envelopes, verification against requirements, the paper's reproduction.
//!
//! ```
//! use rpfc_sim::{scenario::Scenario, controllers::ControllerKind, closed_loop, metrics};
//! let sc = Scenario::load("fig2").unwrap();
//! let (trace, m) = rpfc_sim::run::traced(&sc, ControllerKind::PfcNdo, sc.seed).unwrap();
//! assert_eq!(m, metrics::compute(&sc, "pfc-ndo", sc.seed, &trace));
//! assert!(!m.diverged && trace.termination == closed_loop::Termination::Completed);
//! ```
#![deny(missing_docs)]

pub mod de;
pub mod digest;
pub mod text;

pub mod hardware;
pub mod plant;
pub mod reference;
pub mod sensor;

pub mod controllers;
pub mod scenario;

pub mod closed_loop;
pub mod run;

pub mod compare;
pub mod metrics;
pub mod timing;

pub mod analysis;
pub mod batch;
pub mod output;
pub mod requirements;

pub mod plot;

pub mod jobs;

pub use rpfc_core;
