//! Arbitrary f64 inputs (every bit pattern: NaN, infinities, subnormals, huge values) into
//! every core controller's step: the command is always finite and within the limit (the
//! checks of `crates/rpfc-sim/tests/support/fuzz_checks.rs`).
#![no_main]

#[path = "../../crates/rpfc-sim/tests/support/fuzz_checks.rs"]
mod fuzz_checks;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let values: Vec<f64> = data.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect();
    let steps: Vec<_> = values.chunks_exact(5).map(|c| (c[0], c[1], c[2], c[3], c[4])).collect();
    for mut c in fuzz_checks::core_controllers() {
        if let Err(broken) = fuzz_checks::drive(c.as_mut(), &steps) {
            panic!("{broken}");
        }
    }
});
