//! One module per command: what the CLI (`crates/rpfc`) and the Python package
//! (`crates/rpfc-py`) call, so that every front end runs the same code. [`fly`] (`rpfc run`
//! / `compare`), [`replot`], [`campaign`], [`envelope`] and [`reproduce`] (the paper's
//! Section 4 and the review beyond it), [`verify`] (a requirements file checked over its
//! conditions), [`worst_case`] (the worst point of the box, by search), [`tune`] (controller keys tuned against requirements). The top layer: a job may import every other
//! layer of the crate and its sibling jobs (an envelope is a campaign at every grid point),
//! and nothing imports a job.

pub mod campaign;
pub mod case;
pub mod envelope;
pub mod fly;
pub mod margins;
pub mod replot;
pub mod reproduce;
pub mod sweep;
pub mod tune;
pub mod verify;
pub mod worst_case;
