//! The flight condition of a scenario (`[flight]`), the `[airframe]` table's condition
//! keys, and controller parameters given as tables over Mach.
//!
//! Two ways to give the condition, never both:
//! * `[airframe] v`, `rho` (and `mach`): the paper's Table 1 values by default (947.6 m/s,
//!   0.654 kg/m³, Mach 3), fixed for the run, no scheduling: today's behaviour.
//! * `[flight] mach` + `altitude` (m), or `[flight] profile = [[t, mach, altitude], ...]`:
//!   `V = M a(h)` and `rho = rho(h)` from the ICAO standard atmosphere. The controllers
//!   are built for the condition at `t = 0` and scheduled on the measured condition at
//!   every control instant (air data: `[sensor.mach]`, `[sensor.altitude]`); a profile
//!   also moves the truth plant's condition along the run ([`crate::hardware::flight`]).
//!
//! Giving `[flight]` and any of `[airframe] v`, `rho`, `mach` is an error naming both
//! keys, and so is `[flight] profile` with `mach` or `altitude`. With `[flight]`, the
//! stored file (`rpfc run --out`'s `scenario.toml`) does not write `v`, `rho`, `mach`
//! (they are derived), so it reads back to the same scenario.
//!
//! Accepted: `mach` in [0.05, 20] (the model is the paper's for Mach 1.5 to 3: outside it is
//! extrapolation); `altitude` in the atmosphere's [-2000, 32161] m; a profile of 1 to
//! [`MAX_PROFILE_POINTS`] points with times in [0, 1e6] s strictly increasing; at every
//! point the derived coefficients K1, K2, b2 finite and non-zero.
//!
//! Tables over Mach ([`Scheduled`]): `[pfc] rise_time` is a number or
//! `[[mach, value], ...]` (1 to 8 points, Mach in (0, 20] strictly increasing, values in
//! (0, 100] s), interpolated linearly and clamped at the ends
//! ([`rpfc_core::schedule::MachTable`]). The controllers start from the table's value at
//! the design Mach (the condition at `t = 0`, or `[airframe] mach`) and follow the told
//! Mach when scheduled. Only the rise time is tabulated so far: the other parameters are
//! numbers.

use rpfc_core::schedule::{Grid, MachTable, MAX_TABLE_POINTS};
use rpfc_core::{atmosphere, Airframe, AirframeParams};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::ser::{SerializeStruct, Serializer};
use serde::{Deserialize, Serialize};

use super::grid::GridSpec;
use super::{num, Checker, Scenario, ScenarioError, ScenarioFile, B};
use crate::hardware::air_data::{ALTITUDE_SENSOR_MAX, MACH_SENSOR_MAX};
use crate::hardware::flight::{FlightPlan, MACH_ACCEPTED};

/// Most points of a `[flight] profile`.
pub const MAX_PROFILE_POINTS: usize = 10_000;
/// Largest time of a profile point (s).
const MAX_PROFILE_TIME: f64 = 1e6;

/// The `[flight]` table.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightSettings {
    /// Mach number, in [0.05, 20], with `altitude`. Absent: `[airframe]`'s condition.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mach: Option<f64>,
    /// Geometric altitude (m), in [-2000, 32161], with `mach`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub altitude: Option<f64>,
    /// `[[t, mach, altitude], ...]`: the condition along the run, linear between points,
    /// the end points' beyond them; times strictly increasing. Not with `mach`/`altitude`.
    #[serde(skip_serializing_if = "Option::is_none", deserialize_with = "profile_points")]
    pub profile: Option<Vec<[f64; 3]>>,
}

impl FlightSettings {
    /// No key given (the table is then not written).
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

fn profile_points<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 3]>>, D::Error> {
    struct Rows;
    impl<'de> Visitor<'de> for Rows {
        type Value = Vec<[f64; 3]>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("flight.profile: a list of [t, mach, altitude]")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            loop {
                let field = format!("flight.profile[{}]", out.len());
                let row = crate::de::ExactNumbers::<3> { field: &field, what: "[t, mach, altitude]" };
                match seq.next_element_seed(row)? {
                    Some(p) => out.push(p),
                    None => return Ok(out),
                }
            }
        }
    }
    d.deserialize_seq(Rows).map(Some)
}

/// A parameter given as a number, as a table over Mach `[[mach, value], ...]`, or as a
/// grid over Mach x altitude ([`super::grid`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Scheduled {
    /// One value for every condition.
    Value(f64),
    /// `[mach, value]` points.
    Table(Vec<[f64; 2]>),
    /// A grid of 1-number cells.
    Grid(GridSpec),
}

impl Scheduled {
    /// The value at (`mach`, `altitude`) (a table interpolated linearly over Mach, a grid
    /// bilinearly, both clamped at the ends; one that is not valid gives its first value).
    pub fn at(&self, mach: f64, altitude: f64) -> f64 {
        match self {
            Self::Value(v) => *v,
            Self::Table(points) => match MachTable::new("table", points) {
                Ok(t) => t.at(mach),
                Err(_) => points.first().map_or(f64::NAN, |p| p[1]),
            },
            Self::Grid(g) => match g.core("grid", 1) {
                Some(core) => core.at(mach, altitude)[0],
                None => g.values.first().and_then(|r| r.first()).map_or(f64::NAN, |c| match c {
                    super::grid::Cell::Number(v) => *v,
                    super::grid::Cell::Vector(v) => v.first().copied().unwrap_or(f64::NAN),
                }),
            },
        }
    }

    /// The core grid (`None` for a number or a table that is not valid).
    pub fn grid(&self, field: &'static str) -> Option<Grid> {
        match self {
            Self::Value(_) => None,
            Self::Table(points) => MachTable::new(field, points).ok().map(|t| Grid::from_mach_table(&t)),
            Self::Grid(g) => g.core(field, 1),
        }
    }
}

impl From<f64> for Scheduled {
    fn from(v: f64) -> Self {
        Self::Value(v)
    }
}

impl Serialize for Scheduled {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Value(v) => s.serialize_f64(*v),
            Self::Table(points) => points.serialize(s),
            Self::Grid(g) => g.serialize(s),
        }
    }
}

struct ScheduledVisitor<'a> {
    field: &'a str,
}

impl<'de> Visitor<'de> for ScheduledVisitor<'_> {
    type Value = Scheduled;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "{}: a number, a table over Mach [[mach, value], ...] or a grid {{ mach = [..], altitude = [..], values = [..] }}",
            self.field
        )
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Scheduled, E> {
        Ok(Scheduled::Value(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Scheduled, E> {
        Ok(Scheduled::Value(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Scheduled, E> {
        Ok(Scheduled::Value(v as f64))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Scheduled, A::Error> {
        crate::de::NumberPairs { field: self.field, what: "[mach, value]" }.visit_seq(seq).map(Scheduled::Table)
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Scheduled, A::Error> {
        super::grid::grid_from_map(self.field, map).map(Scheduled::Grid)
    }
}

impl<'de> Deserialize<'de> for Scheduled {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ScheduledVisitor { field: "value" })
    }
}

/// Read `[pfc] rise_time`: a number, a table over Mach or a grid.
pub(crate) fn pfc_rise_time<'de, D: Deserializer<'de>>(d: D) -> Result<Scheduled, D::Error> {
    d.deserialize_any(ScheduledVisitor { field: "pfc.rise_time" })
}

/// Read a scheduled real key (`field` names it in errors).
pub(crate) fn scheduled<'de, D: Deserializer<'de>>(d: D, field: &'static str) -> Result<Scheduled, D::Error> {
    d.deserialize_any(ScheduledVisitor { field })
}

/// The `[airframe]` table as written: the parameters (defaults filled in) and which of
/// the condition keys `v`, `rho`, `mach` the file gives. Two tables are equal when their
/// parameters and `derived` are (the same file, whichever defaults it wrote out).
#[derive(Debug, Clone, Copy, Default)]
pub struct AirframeTable {
    /// The parameters (Table 1 for every key not given).
    pub params: AirframeParams,
    /// `[v, rho, mach]` given in the file.
    pub given: [bool; 3],
    /// The condition comes from `[flight]`: `v`, `rho`, `mach` are not written back.
    pub derived: bool,
}

impl PartialEq for AirframeTable {
    fn eq(&self, other: &Self) -> bool {
        self.params == other.params && self.derived == other.derived
    }
}

impl From<AirframeParams> for AirframeTable {
    fn from(params: AirframeParams) -> Self {
        Self { params, given: [true; 3], derived: false }
    }
}

/// The keys of `[airframe]`, each optional, for [`AirframeTable`]'s reader.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AirframeKeys {
    a_n: Option<f64>,
    b_n: Option<f64>,
    c_n: Option<f64>,
    d_n: Option<f64>,
    a_m: Option<f64>,
    b_m: Option<f64>,
    c_m: Option<f64>,
    d_m: Option<f64>,
    s: Option<f64>,
    d: Option<f64>,
    mass: Option<f64>,
    iyy: Option<f64>,
    tau: Option<f64>,
    v: Option<f64>,
    rho: Option<f64>,
    mach: Option<f64>,
    g: Option<f64>,
}

impl<'de> Deserialize<'de> for AirframeTable {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let k = AirframeKeys::deserialize(d)?;
        let t = AirframeParams::default();
        let params = AirframeParams {
            a_n: k.a_n.unwrap_or(t.a_n),
            b_n: k.b_n.unwrap_or(t.b_n),
            c_n: k.c_n.unwrap_or(t.c_n),
            d_n: k.d_n.unwrap_or(t.d_n),
            a_m: k.a_m.unwrap_or(t.a_m),
            b_m: k.b_m.unwrap_or(t.b_m),
            c_m: k.c_m.unwrap_or(t.c_m),
            d_m: k.d_m.unwrap_or(t.d_m),
            s: k.s.unwrap_or(t.s),
            d: k.d.unwrap_or(t.d),
            mass: k.mass.unwrap_or(t.mass),
            iyy: k.iyy.unwrap_or(t.iyy),
            tau: k.tau.unwrap_or(t.tau),
            v: k.v.unwrap_or(t.v),
            rho: k.rho.unwrap_or(t.rho),
            mach: k.mach.unwrap_or(t.mach),
            g: k.g.unwrap_or(t.g),
        };
        Ok(Self { params, given: [k.v.is_some(), k.rho.is_some(), k.mach.is_some()], derived: false })
    }
}

impl Serialize for AirframeTable {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let p = &self.params;
        let mut st = s.serialize_struct("AirframeParams", if self.derived { 14 } else { 17 })?;
        for (key, v) in [
            ("a_n", p.a_n),
            ("b_n", p.b_n),
            ("c_n", p.c_n),
            ("d_n", p.d_n),
            ("a_m", p.a_m),
            ("b_m", p.b_m),
            ("c_m", p.c_m),
            ("d_m", p.d_m),
            ("s", p.s),
            ("d", p.d),
            ("mass", p.mass),
            ("iyy", p.iyy),
            ("tau", p.tau),
            ("v", p.v),
            ("rho", p.rho),
            ("mach", p.mach),
            ("g", p.g),
        ] {
            if self.derived && matches!(key, "v" | "rho" | "mach") {
                st.skip_field(key)?;
            } else {
                st.serialize_field(key, &v)?;
            }
        }
        st.end()
    }
}

/// The flight condition of a validated file: the design airframe (the condition at
/// `t = 0`) and the plan, or `None` without `[flight]`. Marks the file's `[airframe]` as
/// derived when `[flight]` gives the condition.
pub(super) fn validate_flight(
    c: &Checker,
    file: &mut ScenarioFile,
) -> Result<Option<(AirframeParams, FlightPlan)>, ScenarioError> {
    let sensor = &file.sensor;
    let f = &file.flight;
    if f.is_empty() {
        if sensor.mach.is_some() || sensor.altitude.is_some() {
            let key = if sensor.mach.is_some() { "sensor.mach" } else { "sensor.altitude" };
            return Err(c.fail(
                key,
                "(given)",
                "a flight condition ([flight] mach and altitude, or profile) to measure",
            ));
        }
        return Ok(None);
    }
    // one way to give the condition
    let a = &file.airframe.params;
    for ((given, key), v) in
        file.airframe.given.iter().zip(["airframe.v", "airframe.rho", "airframe.mach"]).zip([a.v, a.rho, a.mach])
    {
        if *given {
            let flight_key = if f.profile.is_some() { "flight.profile" } else { "flight.mach/altitude" };
            return Err(c.fail(
                key,
                num(v),
                &format!("either [airframe] v/rho/mach (Table 1) or {flight_key} (the standard atmosphere), not both"),
            ));
        }
    }
    let points = match (&f.profile, f.mach, f.altitude) {
        (Some(_), Some(_), _) | (Some(_), _, Some(_)) => {
            let key = if f.mach.is_some() { "flight.mach" } else { "flight.altitude" };
            return Err(c.fail(key, "(given)", "either flight.profile or flight.mach/altitude, not both"));
        }
        (Some(profile), None, None) => {
            if profile.is_empty() || profile.len() > MAX_PROFILE_POINTS {
                return Err(c.fail(
                    "flight.profile",
                    format!("{} points", profile.len()),
                    &format!("1 to {MAX_PROFILE_POINTS} [t, mach, altitude] points"),
                ));
            }
            let mut last = f64::NEG_INFINITY;
            for (i, p) in profile.iter().enumerate() {
                let field = format!("flight.profile[{i}]");
                let t = p[0];
                if !(t.is_finite() && (0.0..=MAX_PROFILE_TIME).contains(&t)) {
                    return Err(c.fail(&field, format!("{p:?}"), "[t, mach, altitude] with t in [0, 1e6] s"));
                }
                if t <= last {
                    return Err(c.fail(&field, format!("{p:?}"), "times strictly increasing"));
                }
                last = t;
                check_condition(c, &field, p[1], p[2], &format!("{p:?}"))?;
            }
            profile.clone()
        }
        (None, Some(m), Some(h)) => {
            check_condition(c, "flight.mach", m, h, &num(m))?;
            vec![[0.0, m, h]]
        }
        (None, Some(_), None) => {
            return Err(c.fail("flight.altitude", "(absent)", "an altitude (m) with flight.mach"));
        }
        (None, None, _) => {
            return Err(c.fail("flight.mach", "(absent)", "a Mach number with flight.altitude"));
        }
    };
    let mach_sensor = sensor.mach_sensor();
    let alt_sensor = sensor.altitude_sensor();
    c.within("sensor.mach.bias", mach_sensor.bias, MACH_SENSOR_MAX, "")?;
    c.range("sensor.mach.noise", mach_sensor.noise, B::In(0.0), B::In(MACH_SENSOR_MAX), "")?;
    c.within("sensor.altitude.bias", alt_sensor.bias, ALTITUDE_SENSOR_MAX, "m")?;
    c.range("sensor.altitude.noise", alt_sensor.noise, B::In(0.0), B::In(ALTITUDE_SENSOR_MAX), "m")?;
    let plan = FlightPlan::new(points, mach_sensor, alt_sensor);
    let start = plan.condition(0.0);
    let design = file.airframe.params.at_condition(start.mach, start.altitude).unwrap_or(file.airframe.params);
    file.airframe.derived = true;
    Ok(Some((design, plan)))
}

/// Mach and altitude of a condition (`field` names it, `shown` is the value as given),
/// and the derived coefficients there.
fn check_condition(c: &Checker, field: &str, mach: f64, altitude: f64, shown: &str) -> Result<(), ScenarioError> {
    let [lo, hi] = MACH_ACCEPTED;
    if !(mach.is_finite() && (lo..=hi).contains(&mach)) {
        return Err(c.fail(field, shown, &format!("a Mach number in [{}, {}]", num(lo), num(hi))));
    }
    if !(altitude.is_finite() && (atmosphere::MIN_ALTITUDE..=atmosphere::MAX_ALTITUDE).contains(&altitude)) {
        let (field, shown) =
            if field == "flight.mach" { ("flight.altitude", num(altitude)) } else { (field, shown.to_string()) };
        return Err(c.fail(
            field,
            shown,
            &format!(
                "an altitude in [{}, {}] m (the standard atmosphere)",
                num(atmosphere::MIN_ALTITUDE),
                num(atmosphere::MAX_ALTITUDE)
            ),
        ));
    }
    Ok(())
}

/// Check a parameter that may be a table over Mach: a number in `(0, max]`, or 1 to 8
/// `[mach, value]` points with Mach in (0, 20] strictly increasing and values in
/// `(0, max]`.
pub(super) fn check_scheduled(
    c: &Checker,
    field: &str,
    v: &Scheduled,
    max: f64,
    unit: &str,
    flight: bool,
) -> Result<(), ScenarioError> {
    match v {
        Scheduled::Value(x) => c.positive(field, *x, max, unit).map(|_| ()),
        Scheduled::Grid(g) => super::grid::check_grid(c, field, g, 1, max, unit, flight),
        Scheduled::Table(points) => {
            if points.is_empty() || points.len() > MAX_TABLE_POINTS {
                return Err(c.fail(
                    field,
                    format!("{} points", points.len()),
                    &format!("a number or 1 to {MAX_TABLE_POINTS} [mach, value] points"),
                ));
            }
            let mut last = 0.0;
            for (i, p) in points.iter().enumerate() {
                let f = format!("{field}[{i}]");
                if !(p[0].is_finite() && p[0] > last && p[0] <= 20.0) {
                    let what = if p[0].is_finite() && p[0] > 0.0 && p[0] <= 20.0 {
                        "Mach numbers strictly increasing"
                    } else {
                        "[mach, value] with mach in (0, 20]"
                    };
                    return Err(c.fail(&f, format!("{p:?}"), what));
                }
                last = p[0];
                if !(p[1].is_finite() && p[1] > 0.0 && p[1] <= max) {
                    let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
                    return Err(c.fail(
                        &f,
                        format!("{p:?}"),
                        &format!("[mach, value] with value in (0, {}]{unit}", num(max)),
                    ));
                }
            }
            Ok(())
        }
    }
}

/// The derived coefficients of eq (2) at every point of `plan`: finite and non-zero.
pub(super) fn check_plan_coefficients(
    c: &Checker,
    base: &AirframeParams,
    plan: &FlightPlan,
) -> Result<(), ScenarioError> {
    for (i, p) in plan.points().iter().enumerate() {
        let Some(params) = base.at_condition(p[1], p[2]) else { continue };
        let af = Airframe::new(params);
        for (what, v) in [("K1", af.k1()), ("K2", af.k2()), ("b2", af.b2())] {
            if !v.is_finite() || v == 0.0 {
                let field =
                    if plan.points().len() == 1 { "flight.mach".to_string() } else { format!("flight.profile[{i}]") };
                return Err(c.fail(
                    &field,
                    format!("{what} = {}", num(v)),
                    "a condition whose derived coefficients are finite and non-zero",
                ));
            }
        }
    }
    Ok(())
}

impl super::Scenario {
    /// This scenario at the flight condition `mach`, `altitude` (m) of the standard
    /// atmosphere, validated like a file: `[flight] mach`, `altitude` set (a profile
    /// replaced by the constant condition), `[airframe]`'s `v`, `rho`, `mach` dropped; the
    /// truth plant and the controllers' design model are at that condition, the
    /// air-data sensors kept. Errors name `flight.mach` or `flight.altitude`.
    ///
    /// ```
    /// use rpfc_sim::scenario::Scenario;
    /// let s = Scenario::load("nominal").unwrap().with_flight_condition(2.0, 12_000.0).unwrap();
    /// assert_eq!(s.airframe.mach, 2.0);
    /// assert!((s.airframe.v - 2.0 * 295.07).abs() < 0.01);
    /// assert!(Scenario::load("nominal").unwrap().with_flight_condition(2.0, 40_000.0).is_err());
    /// ```
    pub fn with_flight_condition(&self, mach: f64, altitude: f64) -> Result<Scenario, ScenarioError> {
        let file = with_condition(&self.file, mach, altitude);
        Self::validate(file, &self.name, &self.name)
    }

    /// The condition the controllers are designed at (their parameters' values there
    /// when scheduled): the flight's first condition (`[flight]`), else `[airframe]`'s
    /// Mach at altitude 0 (a grid over altitude needs `[flight]`).
    pub fn design_condition(&self) -> (f64, f64) {
        match self.flight.as_ref().and_then(|p| p.points().first()) {
            Some(p) => (p[1], p[2]),
            None => (self.airframe.mach, 0.0),
        }
    }

    /// PFC's (and its NDO's) schedule: the keys given as tables or grids.
    pub fn pfc_schedule(&self) -> rpfc_core::control::PfcSchedule {
        rpfc_core::control::PfcSchedule {
            rise_time: self.pfc.rise_time.grid("pfc.rise_time"),
            ndo_gains: self.ndo.gains.grid("ndo.gains"),
        }
    }

    /// SDRE's schedule.
    pub fn sdre_schedule(&self) -> rpfc_core::control::SdreSchedule {
        rpfc_core::control::SdreSchedule { q: self.sdre.q.grid("sdre.q"), r: self.sdre.r.grid("sdre.r") }
    }

    /// IOL + ESO's schedule.
    pub fn iol_eso_schedule(&self) -> rpfc_core::control::IolEsoSchedule {
        let io = &self.iol_eso;
        rpfc_core::control::IolEsoSchedule {
            control_bandwidth: io.control_bandwidth.grid("iol_eso.control_bandwidth"),
            observer_bandwidth: io.observer_bandwidth.grid("iol_eso.observer_bandwidth"),
            prefilter_bandwidth: io.prefilter_bandwidth.grid("iol_eso.prefilter_bandwidth"),
        }
    }

    /// Whether any controller key is scheduled (a table or a grid).
    pub fn is_scheduled(&self) -> bool {
        let p = self.pfc_schedule();
        let s = self.sdre_schedule();
        let i = self.iol_eso_schedule();
        [p.rise_time, p.ndo_gains, s.q, s.r, i.control_bandwidth, i.observer_bandwidth, i.prefilter_bandwidth]
            .iter()
            .any(Option::is_some)
    }
}

/// `file` with the flight condition `mach`, `altitude` (m): `[flight]` replaced by the
/// constant condition (a profile dropped), `[airframe]`'s `v`, `rho`, `mach` dropped.
pub(super) fn with_condition(file: &ScenarioFile, mach: f64, altitude: f64) -> ScenarioFile {
    let mut f = file.clone();
    f.flight = FlightSettings { mach: Some(mach), altitude: Some(altitude), profile: None };
    let t = AirframeParams::default();
    f.airframe.params = AirframeParams { v: t.v, rho: t.rho, mach: t.mach, ..f.airframe.params };
    f.airframe.given = [false; 3];
    f
}
