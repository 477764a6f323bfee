//! Controller keys scheduled over the flight condition: a number (or, for `ndo.gains`
//! and `sdre.q`, three numbers) for every condition, or a grid over Mach x altitude.
//!
//! Every real tunable key (`pfc.rise_time`, `ndo.gains`, `sdre.q`, `sdre.r`,
//! `iol_eso.control_bandwidth`, `iol_eso.observer_bandwidth`,
//! `iol_eso.prefilter_bandwidth`) may be given as an inline table
//!
//! ```toml
//! [ndo]
//! gains = { mach = [2, 3, 4], altitude = [0, 20000], values = [
//!     [[20, 30, 40], [22, 33, 44], [25, 35, 45]],   # altitude 0: one cell per Mach
//!     [[15, 25, 35], [18, 28, 38], [20, 30, 40]],   # altitude 20 km
//! ] }
//! ```
//!
//! `mach` (1 to 8 numbers in (0, 20], strictly increasing), `altitude` (m, 0 to 8 numbers
//! in the atmosphere's range, strictly increasing; absent: a table over Mach, one row of
//! values), at most 32 points in all (`MAX_GRID_NODES`: 8 x 4, 5 x 5, 6 x 5...), `values`: one row per altitude, one cell per Mach, each cell a number (or 3
//! numbers for `ndo.gains`, `sdre.q`) in the key's range. The controllers interpolate
//! bilinearly at the measured (air-data) condition, clamped at the edges
//! ([`rpfc_core::schedule::Grid`]); at `t = 0` (and without `[flight]`) they are designed
//! at the scenario's design condition ([`super::Scenario::design_condition`]). A grid
//! over more than one altitude needs `[flight]` (an altitude to read it at).
//! `pfc.rise_time` also keeps its older form `[[mach, value], ...]`. The whole-number
//! keys (`pfc.coincidence`, `pfc.base_functions`) are not schedulable.

use rpfc_core::schedule::{Grid, MAX_TABLE_POINTS};
use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::checker::Checker;
use super::error::ScenarioError;

/// A grid over Mach x altitude as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// The Mach axis.
    pub mach: Vec<f64>,
    /// The altitude axis (m); empty: a table over Mach.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub altitude: Vec<f64>,
    /// One row per altitude (one row when `altitude` is empty), one cell per Mach.
    pub values: Vec<Vec<Cell>>,
}

/// One grid cell: a number, or a vector of numbers (`ndo.gains`, `sdre.q`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Cell {
    /// A number.
    Number(f64),
    /// Numbers.
    Vector(Vec<f64>),
}

impl Cell {
    fn numbers(&self) -> &[f64] {
        match self {
            Self::Number(v) => std::slice::from_ref(v),
            Self::Vector(v) => v,
        }
    }
}

impl GridSpec {
    /// A grid of `width`-number cells from the node values (`values[i_alt][i_mach]`).
    pub fn new(mach: Vec<f64>, altitude: Vec<f64>, values: Vec<Vec<Vec<f64>>>) -> Self {
        let cell = |v: Vec<f64>| if v.len() == 1 { Cell::Number(v[0]) } else { Cell::Vector(v) };
        let values = values.into_iter().map(|row| row.into_iter().map(cell).collect()).collect();
        Self { mach, altitude, values }
    }

    /// The core grid (`None` unless it is valid with `width` numbers per cell).
    pub fn core(&self, field: &'static str, width: usize) -> Option<Grid> {
        let flat: Vec<f64> = self.values.iter().flatten().flat_map(|c| c.numbers().iter().copied()).collect();
        if self.values.iter().flatten().any(|c| c.numbers().len() != width) {
            return None;
        }
        Grid::new(field, &self.mach, &self.altitude, &flat, width).ok()
    }

    /// The first cell's numbers (what a grid that is not valid gives).
    fn first(&self) -> Vec<f64> {
        self.values.first().and_then(|r| r.first()).map(|c| c.numbers().to_vec()).unwrap_or_default()
    }
}

/// Check a grid: axes (1 to 8 points, strictly increasing, Mach in (0, 20], altitude in
/// the atmosphere's range), one row per altitude and one cell per Mach, each cell
/// `width` numbers in `(0, max]`. `flight`: whether the scenario has `[flight]` (needed
/// for more than one altitude). Errors name the element (`ndo.gains.values[1][2]`).
pub(super) fn check_grid(
    c: &Checker,
    field: &str,
    g: &GridSpec,
    width: usize,
    max: f64,
    unit: &str,
    flight: bool,
) -> Result<(), ScenarioError> {
    let axis = |name: &str, v: &[f64], lo: f64, hi: f64, min_len: usize, what: &str| {
        let f = format!("{field}.{name}");
        if v.len() < min_len || v.len() > MAX_TABLE_POINTS {
            return Err(c.fail(&f, format!("{} points", v.len()), &format!("{min_len} to {MAX_TABLE_POINTS} points")));
        }
        let mut last = f64::NEG_INFINITY;
        for (i, &x) in v.iter().enumerate() {
            if !(x.is_finite() && x > lo && x <= hi) {
                return Err(c.fail(&format!("{f}[{i}]"), super::num(x), what));
            }
            if x <= last {
                return Err(c.fail(&format!("{f}[{i}]"), super::num(x), "strictly increasing"));
            }
            last = x;
        }
        Ok(())
    };
    axis("mach", &g.mach, 0.0, 20.0, 1, "a Mach number in (0, 20]")?;
    let (lo, hi) = (rpfc_core::atmosphere::MIN_ALTITUDE, rpfc_core::atmosphere::MAX_ALTITUDE);
    axis(
        "altitude",
        &g.altitude,
        lo - 1e-9,
        hi,
        0,
        &format!("an altitude in [{}, {}] m", super::num(lo), super::num(hi)),
    )?;
    if g.altitude.len() > 1 && !flight {
        return Err(c.fail(
            &format!("{field}.altitude"),
            format!("{} altitudes", g.altitude.len()),
            "one altitude without [flight] (a grid over altitude is read at the flight's altitude)",
        ));
    }
    let rows = g.altitude.len().max(1);
    let max_nodes = rpfc_core::schedule::MAX_GRID_NODES;
    if rows * g.mach.len() > max_nodes {
        return Err(c.fail(
            &format!("{field}.values"),
            format!("{} x {} points", rows, g.mach.len()),
            &format!("at most {max_nodes} grid points (altitudes x Mach numbers)"),
        ));
    }
    if g.values.len() != rows {
        return Err(c.fail(
            &format!("{field}.values"),
            format!("{} rows", g.values.len()),
            &format!("one row per altitude ({rows})"),
        ));
    }
    let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
    for (i, row) in g.values.iter().enumerate() {
        if row.len() != g.mach.len() {
            return Err(c.fail(
                &format!("{field}.values[{i}]"),
                format!("{} cells", row.len()),
                &format!("one cell per Mach number ({})", g.mach.len()),
            ));
        }
        for (j, cell) in row.iter().enumerate() {
            let f = format!("{field}.values[{i}][{j}]");
            let n = cell.numbers();
            if n.len() != width {
                let what = if width == 1 { "a number".to_string() } else { format!("exactly {width} numbers") };
                return Err(c.fail(&f, format!("{} numbers", n.len()), &what));
            }
            for (k, &v) in n.iter().enumerate() {
                if !(v.is_finite() && v > 0.0 && v <= max) {
                    let f = if width == 1 { f.clone() } else { format!("{f}[{k}]") };
                    return Err(c.fail(&f, super::num(v), &format!("a value in (0, {}]{unit}", super::num(max))));
                }
            }
        }
    }
    Ok(())
}

/// Three numbers (`ndo.gains`, `sdre.q`) for every condition, or a grid of them.
#[derive(Debug, Clone, PartialEq)]
pub enum ScheduledVec {
    /// The same three numbers everywhere.
    Value([f64; 3]),
    /// A grid of 3-number cells.
    Grid(GridSpec),
}

impl ScheduledVec {
    /// The value at (`mach`, `altitude`) (a grid that is not valid: its first cell).
    pub fn at(&self, mach: f64, altitude: f64) -> [f64; 3] {
        match self {
            Self::Value(v) => *v,
            Self::Grid(g) => match g.core("grid", 3) {
                Some(core) => {
                    let [a, b, c] = core.at(mach, altitude);
                    [a, b, c]
                }
                None => {
                    let f = g.first();
                    [0, 1, 2].map(|i| f.get(i).copied().unwrap_or(f64::NAN))
                }
            },
        }
    }

    /// The core grid (`None` for a fixed value or a grid that is not valid).
    pub fn grid(&self, field: &'static str) -> Option<Grid> {
        match self {
            Self::Value(_) => None,
            Self::Grid(g) => g.core(field, 3),
        }
    }
}

impl From<[f64; 3]> for ScheduledVec {
    fn from(v: [f64; 3]) -> Self {
        Self::Value(v)
    }
}

impl Serialize for ScheduledVec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Value(v) => v.serialize(s),
            Self::Grid(g) => g.serialize(s),
        }
    }
}

struct VecVisitor<'a> {
    field: &'a str,
    what: &'a str,
}

impl<'de> Visitor<'de> for VecVisitor<'_> {
    type Value = ScheduledVec;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}: exactly 3 numbers, or a grid {{ mach = [..], altitude = [..], values = [..] }}", self.field)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<ScheduledVec, A::Error> {
        crate::de::ExactNumbers::<3> { field: self.field, what: self.what }.visit_seq(seq).map(ScheduledVec::Value)
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<ScheduledVec, A::Error> {
        grid_from_map(self.field, map).map(ScheduledVec::Grid)
    }
}

/// A [`GridSpec`] read from a map, errors prefixed with `field`.
pub(super) fn grid_from_map<'de, A: MapAccess<'de>>(field: &str, map: A) -> Result<GridSpec, A::Error> {
    GridSpec::deserialize(de::value::MapAccessDeserializer::new(map))
        .map_err(|e: A::Error| de::Error::custom(format_args!("{field}: {e}")))
}

impl<'de> Deserialize<'de> for ScheduledVec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(VecVisitor { field: "value", what: "" })
    }
}

/// Read `[ndo] gains`.
pub(crate) fn ndo_gains<'de, D: Deserializer<'de>>(d: D) -> Result<ScheduledVec, D::Error> {
    d.deserialize_any(VecVisitor { field: "ndo.gains", what: "[l_alpha, l_q, l_delta]" })
}

/// Read `[sdre] q`.
pub(crate) fn sdre_q<'de, D: Deserializer<'de>>(d: D) -> Result<ScheduledVec, D::Error> {
    d.deserialize_any(VecVisitor { field: "sdre.q", what: "[q_alpha, q_q, q_delta]" })
}

#[cfg(test)]
mod tests {
    use crate::scenario::Scenario;

    fn err(body: &str) -> String {
        Scenario::from_toml(&format!("duration = 3.0\n{body}"), "t.toml", "t").unwrap_err().to_string()
    }

    #[test]
    fn bad_grids_get_one_line_errors_naming_the_element() {
        let f = "[flight]\nmach = 3.0\naltitude = 0.0\n";
        for (body, want) in [
            ("[pfc]\nrise_time = { mach = [3, 2], values = [[0.2, 0.3]] }", "pfc.rise_time.mach[1] = 2: expected strictly increasing"),
            ("[pfc]\nrise_time = { mach = [2, 3], values = [[0.2]] }", "pfc.rise_time.values[0] = 1 cells: expected one cell per Mach number (2)"),
            ("[pfc]\nrise_time = { mach = [2, 3], altitude = [0, 1], values = [[0.2, 0.3]] }", "pfc.rise_time.values = 1 rows: expected one row per altitude (2)"),
            ("[ndo]\ngains = { mach = [2], values = [[20]] }", "ndo.gains.values[0][0] = 1 numbers: expected exactly 3 numbers"),
            ("[ndo]\ngains = { mach = [2], values = [[[20, 30, 0]]] }", "ndo.gains.values[0][0][2] = 0: expected a value in (0, 10000] 1/s"),
            ("[sdre]\nr = { mach = [2], values = [[[1, 2, 3]]] }", "sdre.r.values[0][0] = 3 numbers: expected a number"),
            ("[iol_eso]\ncontrol_bandwidth = { mach = [25], values = [[1]] }", "iol_eso.control_bandwidth.mach[0] = 25: expected a Mach number in (0, 20]"),
            ("[iol_eso]\ncontrol_bandwidth = { mach = [1, 2, 3, 4, 5, 6, 7, 8, 9], values = [[1, 1, 1, 1, 1, 1, 1, 1, 1]] }", "iol_eso.control_bandwidth.mach = 9 points: expected 1 to 8 points"),
        ] {
            let e = err(&format!("{f}{body}"));
            assert!(e.contains(want) && !e.contains('\n'), "{body}\n{e}");
        }
        // more than one altitude needs [flight]
        let e = err("[pfc]\nrise_time = { mach = [2], altitude = [0, 1000], values = [[0.2], [0.3]] }");
        assert!(e.contains("pfc.rise_time.altitude = 2 altitudes: expected one altitude without [flight]"), "{e}");
        // the whole-number keys are not schedulable
        let e = err("[pfc]\ncoincidence = { mach = [2], values = [[7]] }");
        assert!(e.contains("pfc.coincidence") && !e.contains('\n'), "{e}");
    }
}
