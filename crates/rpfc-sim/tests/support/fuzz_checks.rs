//! What fuzzing checks, defined once: included with `#[path]` by the property-test fuzzing
//! (`crates/rpfc-sim/tests/fuzz.rs`) and by the libFuzzer targets (`fuzz/fuzz_targets/`),
//! which differ only in how they make inputs. An `Err` names the broken invariant.
#![allow(dead_code)] // each includer uses part of it

use rpfc_core::control::{IolEso, IolEsoParams, Pfc, PfcParams, Sdre, SdreParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, Controller, Measurement};
use rpfc_sim::closed_loop::simulate;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

/// The soft command limit of the default parameters (deg).
const COMMAND_LIMIT: f64 = 20.0;

/// Every core controller with the default (paper) parameters, SDRE both warm and cold.
pub fn core_controllers() -> Vec<Box<dyn Controller>> {
    let af = Airframe::default();
    vec![
        Box::new(Pfc::new(af, PfcParams::default(), None).unwrap()),
        Box::new(Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap()),
        Box::new(Sdre::new(af, SdreParams::default()).unwrap()),
        Box::new(Sdre::new(af, SdreParams { warm_start: false, ..SdreParams::default() }).unwrap()),
        Box::new(IolEso::new(af, IolEsoParams::default()).unwrap()),
    ]
}

/// Step `c` through `steps` of `(t, alpha, q, delta, reference)`, any f64 values: every
/// command must be finite and within the soft limit.
pub fn drive(c: &mut dyn Controller, steps: &[(f64, f64, f64, f64, f64)]) -> Result<(), String> {
    for &(t, alpha, q, delta, r) in steps {
        let u = c.update(t, &Measurement { alpha, q, delta }, &move |_t: f64| r);
        if !(u.is_finite() && u.abs() <= COMMAND_LIMIT) {
            return Err(format!("u = {u} for t {t} x [{alpha}, {q}, {delta}] r {r}"));
        }
    }
    Ok(())
}

/// Fly the first `periods` control periods of an accepted scenario with every controller
/// that its parameters build: every recorded row must be finite and every command within
/// the scenario's soft limit.
pub fn fly_short(mut sc: Scenario, periods: f64) -> Result<(), String> {
    sc.duration = sc.duration.min(periods * sc.control_period);
    let plant = sc.plant();
    for kind in ControllerKind::ALL {
        let Ok(mut c) = kind.build(&sc) else { continue };
        let run = simulate(&sc, &plant, &mut c, kind.noise_std(&sc), &mut NoiseStream::new(1, 0));
        for s in &run.samples {
            if !(s.u.is_finite() && s.u.abs() <= sc.servo.command_limit) {
                return Err(format!("{kind}: u = {}", s.u));
            }
            if !s.x.iter().chain(&s.meas).chain(&s.d).all(|v| v.is_finite()) {
                return Err(format!("{kind}: non-finite row {s:?}"));
            }
        }
    }
    Ok(())
}
