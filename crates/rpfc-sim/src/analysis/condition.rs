//! A flight condition: the airframe of Table 1 flown at a Mach number and an altitude of
//! the ICAO standard atmosphere ([`rpfc_core::atmosphere`]), with what an engineer asks
//! first about it: the air data, the speed and dynamic pressure, the coefficients of
//! eq (2) at an angle of attack, the trim there, and the open-loop poles of the airframe
//! and servo linearized about that trim (`rpfc flight-condition`).
//!
//! * Speed `V = M a(h)`, density `rho(h)`, dynamic pressure `Q = rho V² / 2`; the Mach
//!   number also enters eq (2) directly (`c_n (2 - M/3)`, `c_m (-7 + 8M/3)`).
//! * Trim at `alpha`: `alpha' = q' = 0` with the servo at rest, so `delta = u = -f2(alpha)
//!   / b2` and `q = -(f1(alpha) + b1(alpha) delta)`. It is feasible when `|delta|` is within
//!   the servo's position limit.
//! * Open-loop poles: the eigenvalues of the Jacobian of `f(x) + g u` at the trim (central
//!   differences of [`rpfc_core::Airframe::derivative`]). The servo row is `[0, 0, -1/tau]`,
//!   so the poles are `-1/tau` and the roots of the 2 x 2 short-period block.
//! * Validity: the aerodynamic model is the generic missile of the paper's Table 1 (the
//!   Reichert model of the robust-missile-autopilot literature), given for Mach 1.5 to 3
//!   and |alpha| <= 20 deg; outside it the numbers are extrapolation
//!   (`in_validity_range: false`).

use rpfc_core::atmosphere;
use rpfc_core::{Airframe, AirframeParams, Vector3};
use serde::Serialize;

use crate::hardware::flight::MACH_ACCEPTED;

/// The Mach range of the model's validity.
pub const MACH_RANGE: [f64; 2] = [1.5, 3.0];
/// The largest |alpha| of the model's validity (deg).
pub const ALPHA_LIMIT: f64 = 20.0;

/// The warning for command levels outside the aerodynamic model's range (|alpha| >
/// [`ALPHA_LIMIT`]), as `rpfc flight-condition` gives it: `None` when every level is in it.
pub fn alpha_warning(alphas: &[f64]) -> Option<String> {
    let out: Vec<String> = alphas.iter().filter(|a| a.abs() > ALPHA_LIMIT).map(|a| format!("{a}")).collect();
    (!out.is_empty()).then(|| {
        format!(
            "warning: alpha = {} deg is outside the model's validity (|alpha| <= {ALPHA_LIMIT} deg): the margins there are an extrapolation",
            out.join(", ")
        )
    })
}

/// A flight condition and its numbers (the JSON of `rpfc flight-condition --json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlightCondition {
    /// Mach number.
    pub mach: f64,
    /// Geometric altitude (m).
    pub altitude: f64,
    /// Temperature (K).
    pub temperature: f64,
    /// Pressure (Pa).
    pub pressure: f64,
    /// Density (kg/m³).
    pub density: f64,
    /// Speed of sound (m/s).
    pub speed_of_sound: f64,
    /// True airspeed V = M a (m/s).
    pub speed: f64,
    /// Dynamic pressure Q = rho V² / 2 (Pa).
    pub dynamic_pressure: f64,
    /// Angle of attack (deg).
    pub alpha: f64,
    /// f1(alpha) / alpha (1/s).
    pub f1_over_alpha: f64,
    /// b1(alpha) (1/s).
    pub b1: f64,
    /// f2(alpha) / alpha (1/s²).
    pub f2_over_alpha: f64,
    /// b2 (1/s²).
    pub b2: f64,
    /// Open-loop poles at the trim, `[re, im]` (1/s).
    pub open_loop_poles: Vec<[f64; 2]>,
    /// Trim fin deflection (deg).
    pub trim_delta: f64,
    /// Trim pitch rate (deg/s).
    pub trim_q: f64,
    /// |trim_delta| within the servo position limit.
    pub trim_feasible: bool,
    /// Mach in [1.5, 3] and |alpha| <= 20 deg.
    pub in_validity_range: bool,
}

/// Why a flight condition cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConditionError {
    /// A value out of range.
    #[error("{field} = {}: expected {expected}", short(*value))]
    Invalid {
        /// The option.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What is accepted.
        expected: String,
    },
}

/// A number for a message: exponent form beyond 1e6 or below 1e-4 (never 309 digits).
fn short(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `base` (Table 1's coefficients and geometry) at Mach `mach` and geometric altitude
/// `altitude` (m): `v`, `rho` and `mach` replaced.
pub fn airframe_at(base: AirframeParams, mach: f64, altitude: f64) -> Result<AirframeParams, ConditionError> {
    if !(mach.is_finite() && (MACH_ACCEPTED[0]..=MACH_ACCEPTED[1]).contains(&mach)) {
        return Err(ConditionError::Invalid {
            field: "mach",
            value: mach,
            expected: format!("a Mach number in [{}, {}]", MACH_ACCEPTED[0], MACH_ACCEPTED[1]),
        });
    }
    // the scenario's `[flight]` and the scheduled controllers use the same function
    base.at_condition(mach, altitude).ok_or_else(|| ConditionError::Invalid {
        field: "altitude",
        value: altitude,
        expected: format!(
            "a geometric altitude in [{}, {}] m (the standard atmosphere's range here)",
            atmosphere::MIN_ALTITUDE,
            atmosphere::MAX_ALTITUDE
        ),
    })
}

/// The flight condition at `mach`, `altitude` (m) and `alpha` (deg), with `position_limit`
/// (deg) for the trim's feasibility.
pub fn flight_condition(
    base: AirframeParams,
    mach: f64,
    altitude: f64,
    alpha: f64,
    position_limit: f64,
) -> Result<FlightCondition, ConditionError> {
    if !(alpha.is_finite() && alpha.abs() <= 90.0) {
        return Err(ConditionError::Invalid {
            field: "alpha",
            value: alpha,
            expected: "an angle within ±90 deg".into(),
        });
    }
    let params = airframe_at(base, mach, altitude)?;
    let air = atmosphere::standard(altitude).expect("checked by airframe_at");
    let af = Airframe::new(params);
    let b2 = af.b2();
    let trim_delta = -af.f2(alpha) / b2;
    let trim_q = -(af.f1(alpha) + af.b1(alpha) * trim_delta);
    let x = Vector3::new(alpha, trim_q, trim_delta);
    let jac = jacobian(&af, &x, trim_delta);
    // block triangular: the servo pole and the short-period pair
    let (a11, a12, a21, a22) = (jac[(0, 0)], jac[(0, 1)], jac[(1, 0)], jac[(1, 1)]);
    let (tr, det) = (a11 + a22, a11 * a22 - a12 * a21);
    let disc = tr * tr / 4.0 - det;
    let mut poles = if disc >= 0.0 {
        vec![[tr / 2.0 + disc.sqrt(), 0.0], [tr / 2.0 - disc.sqrt(), 0.0]]
    } else {
        vec![[tr / 2.0, (-disc).sqrt()], [tr / 2.0, -(-disc).sqrt()]]
    };
    poles.push([-1.0 / af.tau(), 0.0]); // the servo row is exactly [0, 0, -1/tau]
    let in_validity_range = (MACH_RANGE[0]..=MACH_RANGE[1]).contains(&mach) && alpha.abs() <= ALPHA_LIMIT;
    Ok(FlightCondition {
        mach,
        altitude,
        temperature: air.temperature,
        pressure: air.pressure,
        density: air.density,
        speed_of_sound: air.speed_of_sound,
        speed: params.v,
        dynamic_pressure: params.dynamic_pressure(),
        alpha,
        f1_over_alpha: af.f1a(alpha),
        b1: af.b1(alpha),
        f2_over_alpha: af.f2a(alpha),
        b2,
        open_loop_poles: poles,
        trim_delta,
        trim_q,
        trim_feasible: trim_delta.abs() <= position_limit,
        in_validity_range,
    })
}

/// The Jacobian of `f(x) + g u` with respect to `x` (central differences).
fn jacobian(af: &Airframe, x: &Vector3, u: f64) -> rpfc_core::Matrix3 {
    let mut j = rpfc_core::Matrix3::zeros();
    for c in 0..3 {
        let h = 1e-6 * x[c].abs().max(1.0);
        let mut xp = *x;
        let mut xm = *x;
        xp[c] += h;
        xm[c] -= h;
        let d = (af.derivative(&xp, u) - af.derivative(&xm, u)) / (2.0 * h);
        j.set_column(c, &d);
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_one_condition_gives_the_papers_poles() {
        // PAPER-NOTES: open-loop poles at alpha = 0 about +5.69, -5.71, -10 with Table 1's
        // V = 947.6 m/s and rho = 0.654; the standard atmosphere at 6096 m gives V = 948.1,
        // rho = 0.6531: the poles move by well under 1 %.
        let fc = flight_condition(AirframeParams::default(), 3.0, 6096.0, 0.0, 20.0).unwrap();
        let mut re: Vec<f64> = fc.open_loop_poles.iter().map(|p| p[0]).collect();
        re.sort_by(f64::total_cmp);
        assert!((re[0] + 10.0).abs() < 1e-6, "{re:?}");
        assert!((re[1] + 5.71).abs() < 0.05 && (re[2] - 5.69).abs() < 0.05, "{re:?}");
        assert!(fc.open_loop_poles.iter().all(|p| p[1] == 0.0));
        assert!((fc.speed - 948.1).abs() < 0.1 && (fc.density - 0.6531).abs() < 1e-4);
        assert_eq!(fc.trim_delta, 0.0);
        assert!(fc.in_validity_range && fc.trim_feasible);
        // with Table 1's own V and rho exactly: +5.683 and -5.711, the notes' "about" values
        let af = Airframe::new(AirframeParams::default());
        let j = jacobian(&af, &Vector3::zeros(), 0.0);
        let (tr, det) = (j[(0, 0)] + j[(1, 1)], j[(0, 0)] * j[(1, 1)] - j[(0, 1)] * j[(1, 0)]);
        let d = (tr * tr / 4.0 - det).sqrt();
        assert!(
            (tr / 2.0 + d - 5.69).abs() < 0.01 && (tr / 2.0 - d + 5.71).abs() < 0.01,
            "{} {}",
            tr / 2.0 + d,
            tr / 2.0 - d
        );
    }

    #[test]
    fn trim_balances_the_pitch_moment() {
        let fc = flight_condition(AirframeParams::default(), 2.5, 8000.0, 10.0, 20.0).unwrap();
        let params = airframe_at(AirframeParams::default(), 2.5, 8000.0).unwrap();
        let af = Airframe::new(params);
        let xdot = af.derivative(&Vector3::new(10.0, fc.trim_q, fc.trim_delta), fc.trim_delta);
        assert!(xdot.norm() < 1e-9, "{xdot:?}");
        assert!(!flight_condition(AirframeParams::default(), 3.5, 6096.0, 0.0, 20.0).unwrap().in_validity_range);
        assert!(airframe_at(AirframeParams::default(), 3.0, 40_000.0).is_err());
        assert!(flight_condition(AirframeParams::default(), f64::NAN, 0.0, 0.0, 20.0).is_err());
    }
}
