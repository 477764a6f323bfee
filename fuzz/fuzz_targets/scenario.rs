//! Scenario text -> parse -> validate -> (if accepted) a short simulation with every
//! controller. Must never panic; an accepted run records only finite values and commands
//! within the soft limit (the checks of `crates/rpfc-sim/tests/support/fuzz_checks.rs`).
#![no_main]

#[path = "../../crates/rpfc-sim/tests/support/fuzz_checks.rs"]
mod fuzz_checks;

use libfuzzer_sys::fuzz_target;
use rpfc_sim::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(sc) = Scenario::from_toml(text, "fuzz", "fuzz") else { return };
    if let Err(broken) = fuzz_checks::fly_short(sc, 20.0) {
        panic!("{broken}");
    }
});
