//! Scenario text -> parse -> validate -> (if accepted) a short simulation with every
//! controller. Must never panic; an accepted run records only finite values.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rpfc_sim::closed_loop::simulate;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(mut sc) = Scenario::from_toml(text, "fuzz", "fuzz") else { return };
    sc.duration = sc.duration.min(20.0 * sc.control_period);
    let plant = sc.plant();
    for kind in ControllerKind::ALL {
        let Ok(mut c) = kind.build(&sc) else { continue };
        let run = simulate(&sc, &plant, &mut c, kind.noise_std(&sc), &mut NoiseStream::new(1, 0));
        for s in &run.samples {
            assert!(s.u.is_finite() && s.u.abs() <= sc.servo.command_limit);
            assert!(s.x.iter().chain(&s.meas).chain(&s.d).all(|v| v.is_finite()));
        }
    }
});
