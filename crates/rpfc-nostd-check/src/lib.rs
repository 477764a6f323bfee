//! A `no_std` consumer of `rpfc-core`: links the core and calls a control step of every
//! controller. Building it proves that no dependency of the core needs `std`.
#![no_std]

use core::panic::PanicInfo;

use rpfc_core::control::{IolEso, IolEsoParams, Pfc, PfcParams, Sdre, SdreParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, Controller, Measurement};

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

fn reference(t: f64) -> f64 {
    if t < 2.0 {
        15.0
    } else {
        -10.0
    }
}

/// One step of each controller from a fresh state; returns the sum of the commands.
#[no_mangle]
pub extern "C" fn rpfc_nostd_check(alpha: f64, q: f64, delta: f64) -> f64 {
    let af = Airframe::default();
    let m = Measurement { alpha, q, delta };
    let mut total = 0.0;
    if let Ok(mut c) = Pfc::new(af, PfcParams::default(), Some(NdoParams::default())) {
        total += c.update(0.0, &m, &reference);
    }
    if let Ok(mut c) = Sdre::new(af, SdreParams::default()) {
        total += c.update(0.0, &m, &reference);
    }
    if let Ok(mut c) = IolEso::new(af, IolEsoParams::default()) {
        total += c.update(0.0, &m, &reference);
    }
    total
}
