//! The command-line tests: the real `rpfc` binary (`CARGO_BIN_EXE_rpfc`) driven as a user
//! would drive it, one module per area. They are one test binary, so that the harness runs
//! them all in parallel and the test profile links once (`cargo test -p rpfc --test
//! commands verify::` runs one module).

mod cli;
mod docs;
mod envelope;
mod hostile;
mod hostile2;
mod margins;
mod merge_tampering;
mod slurm;
mod support;
mod tune;
mod vary;
mod verify;
mod verify_slurm;
mod worst_case;
