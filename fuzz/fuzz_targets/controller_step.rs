//! Arbitrary f64 inputs (every bit pattern: NaN, infinities, subnormals, huge values) into
//! every core controller's step: the command is always finite and within the limit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rpfc_core::control::{IolEso, IolEsoParams, Pfc, PfcParams, Sdre, SdreParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, Controller, Measurement};

fn check(mut c: impl Controller, values: &[f64]) {
    for chunk in values.chunks_exact(5) {
        let r = chunk[4];
        let u = c.update(chunk[0], &Measurement { alpha: chunk[1], q: chunk[2], delta: chunk[3] }, &move |_t: f64| r);
        assert!(u.is_finite() && u.abs() <= 20.0, "u = {u}");
    }
}

fuzz_target!(|data: &[u8]| {
    let values: Vec<f64> = data.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect();
    let af = Airframe::default();
    check(Pfc::new(af, PfcParams::default(), None).unwrap(), &values);
    check(Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap(), &values);
    check(Sdre::new(af, SdreParams::default()).unwrap(), &values);
    check(Sdre::new(af, SdreParams { warm_start: false, ..SdreParams::default() }).unwrap(), &values);
    check(IolEso::new(af, IolEsoParams::default()).unwrap(), &values);
});
