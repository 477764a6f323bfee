//! The library's integration tests (the fuzz targets apart, `tests/fuzz.rs`): one test
//! binary, one module per area, so that the harness runs them all in parallel and the
//! test profile links once (`cargo test -p rpfc-sim --test lab dropout::` runs one).

mod campaign;
mod closed_loop;
mod delay;
mod dropout;
mod flight;
mod hardware;
mod limit_cycle;
mod malformed;
mod report;
mod schedule;
mod sensor_delay;
