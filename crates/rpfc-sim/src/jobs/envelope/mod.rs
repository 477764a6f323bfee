//! Flight envelopes (`rpfc envelope`): a campaign at every point of a Mach x altitude
//! grid, on the one batch engine ([`crate::batch`]). A job: it may import every layer
//! below the jobs and the campaign job ([`crate::jobs::campaign`]: each point is a
//! campaign, with the campaign's sampling, statistics and shard checks).
//!
//! # What is flown
//! Grid point `g` (Mach-major: `g = im * n_alt + ia`) flies the scenario at that flight
//! condition ([`scenario_at`]: the airframe at Mach `M`, `V = M a(h)`, `rho = rho(h)` of
//! the ICAO standard atmosphere, computed once per point) with the campaign's runs: the
//! 256 corners of the uncertainty box and the centre (`--corners`), or `N` Monte Carlo
//! samples (`--samples N`). Run `r` of every point is the same sample (common random
//! numbers: its parameters from ChaCha8 stream `2 r`, its noise from stream `2 r + 1`):
//! so a difference between two points is the flight condition, not the draw. The batch
//! index of run `r` of point `g` is `i = g R + r` (`R` runs per point): its inputs and its
//! randomness depend only on `(seed, i)`, and each point is exactly the campaign
//! `rpfc campaign` runs on the scenario at that condition (the tests check it).
//!
//! Per point, `trim_feasible`: the steady fin of every command level of the scenario's
//! reference ([`command_levels`]) at that condition, `delta* = -f2(alpha_c) / b2` of the
//! nominal airframe ([`crate::analysis::trim::nominal_trim`]), is within the servo's
//! position limit.
//!
//! With `margins` ([`margins`]), the stability margins of each point and controller
//! (the nominal plant at that condition, the worst over the command levels) are computed
//! on the engine before the point's runs and written as four more columns and heatmaps.
//!
//! # Execution
//! The runs of the shard's points go through [`crate::batch::for_each_ordered`] (chunks
//! of runs across points, in parallel, results in index order); a point's rows are
//! aggregated as soon as its last run arrives, so memory holds one chunk of runs and one
//! point's four numbers per run. The per-run cost is a campaign run's: the scenario,
//! the trim check and the campaign of each point are set up once, before the runs.
//!
//! # Files
//! `envelope.csv` (one row per point and controller: [`ENVELOPE_HEADER`]), one heatmap per
//! metric ([`METRICS`], `<metric>.svg` / `.png`: a panel per controller; diverged points
//! and infeasible trims marked), `summary.md` (the worst point per controller) and
//! `envelope.json` (every setting, the point range, the SHA-256 of each other file).
//!
//! # Shards and merge
//! `--shard K/N` flies a contiguous block of grid points ([`crate::batch::plan::shard_range`]
//! over the points); [`EnvelopeShards`] checks shards (manifests, digests, settings,
//! tiling, every row against the grid and the recomputed trim, summaries against the
//! rows, and the first point of each shard flown again) and writes the directory one
//! machine writes, byte for byte.

mod files;
pub mod margins;
mod merge;
mod summary;

use std::sync::atomic::AtomicUsize;

use crate::analysis::trim::nominal_trim;
use crate::batch::plan::shard_range;
use crate::batch::{for_each_ordered, invalid, BatchError, Exec};
use crate::controllers::ControllerKind;
use crate::jobs::campaign::sampling::Mode;
use crate::jobs::campaign::stats::Stats;
use crate::jobs::campaign::Campaign;
use crate::output::StagedDir;
use crate::reference::{Interpolation, ReferenceSignal};
use crate::scenario::Scenario;

pub use files::{
    files_of, header, metrics, EnvelopeManifest, EnvelopeRow, EnvelopeWriter, ENVELOPE_FILES, ENVELOPE_HEADER,
    LIMIT_CYCLE_COLUMN, METRICS,
};
pub use merge::EnvelopeShards;
pub use summary::summary_markdown;

/// The most values of one grid axis.
pub const MAX_AXIS: usize = 1000;
/// The most grid points.
pub const MAX_POINTS: usize = 10_000;

/// `--mach` / `--altitude`: one value or `lo:hi:step` (`lo`, `lo + step`, ... up to `hi`
/// inclusive, within 1e-9 step; each value rounded to 1e-9), each value in `[min, max]`.
///
/// ```
/// let m = rpfc_sim::jobs::envelope::parse_axis("mach", "1.5:3.5:0.25", 0.1, 20.0).unwrap();
/// assert_eq!(m.len(), 9);
/// assert_eq!((m[0], m[8]), (1.5, 3.5));
/// assert!(rpfc_sim::jobs::envelope::parse_axis("mach", "3:1:0.5", 0.1, 20.0).is_err());
/// ```
pub fn parse_axis(field: &str, text: &str, min: f64, max: f64) -> Result<Vec<f64>, BatchError> {
    let bad = || {
        invalid(
            field,
            crate::text::escape_controls(text),
            &format!(
                "a number in [{min}, {max}], or lo:hi:step with {min} <= lo <= hi <= {max}, step > 0 and at most {MAX_AXIS} values"
            ),
        )
    };
    let num = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    let ok = |v: f64| (min..=max).contains(&v);
    let parts: Vec<&str> = text.split(':').collect();
    match parts.as_slice() {
        [one] => num(one).filter(|v| ok(*v)).map(|v| vec![v + 0.0]).ok_or_else(bad),
        [a, b, step] => {
            let (a, b, step) = (num(a).ok_or_else(bad)?, num(b).ok_or_else(bad)?, num(step).ok_or_else(bad)?);
            if !(ok(a) && ok(b) && a <= b && step > 0.0) {
                return Err(bad());
            }
            let n = ((b - a) / step + 1e-9).floor();
            if n.is_nan() || n >= MAX_AXIS as f64 {
                return Err(bad());
            }
            Ok((0..=n as usize).map(|i| ((a + i as f64 * step) * 1e9).round() / 1e9 + 0.0).filter(|v| ok(*v)).collect())
        }
        _ => Err(bad()),
    }
}

/// The scenario at Mach `mach` and geometric altitude `altitude` (m):
/// [`Scenario::with_flight_condition`] (`[flight] mach / altitude`: `v = M a(h)` and `rho =
/// rho(h)` of the standard atmosphere, the controllers designed there), everything else
/// the scenario's (validated again).
pub fn scenario_at(scenario: &Scenario, mach: f64, altitude: f64) -> Result<Scenario, BatchError> {
    scenario.with_flight_condition(mach, altitude).map_err(|e| {
        let text = e.to_string();
        let field = if text.contains("flight.mach") {
            "mach"
        } else if text.contains("flight.altitude") {
            "altitude"
        } else {
            "flight condition"
        };
        invalid(field, format!("Mach {mach}, {altitude} m"), &text)
    })
}

/// The command levels of a reference (deg): the values it holds (at the start and after
/// each step within `duration`), the extremes of a sine (and of eq 27's sine part,
/// ±10), every point of a linear table.
pub fn command_levels(reference: &ReferenceSignal, duration: f64) -> Vec<f64> {
    let mut v = vec![reference.value(0.0)];
    match reference {
        ReferenceSignal::Sine { amplitude, offset, .. } => {
            v.extend([offset + amplitude.abs(), offset - amplitude.abs()]);
        }
        ReferenceSignal::Table { points, interpolation: Interpolation::Linear } => {
            v.extend(points.iter().filter(|p| p[0] <= duration).map(|p| p[1]));
        }
        _ => {
            v.extend(reference.step_times().into_iter().filter(|&t| t <= duration).map(|t| reference.value(t)));
            if matches!(reference, ReferenceSignal::Eq27) && duration > 6.0 {
                v.extend([10.0, -10.0]);
            }
        }
    }
    v
}

/// Whether the steady fin `delta* = -f2(alpha_c) / b2` of every command level of the
/// scenario's reference is within its servo position limit.
pub fn trim_feasible(scenario: &Scenario) -> bool {
    command_levels(&scenario.reference, scenario.duration)
        .into_iter()
        .all(|a| nominal_trim(scenario, a).z.abs() <= scenario.servo.position_limit)
}

/// A flight envelope to fly.
///
/// ```
/// use std::sync::atomic::AtomicUsize;
/// use rpfc_sim::jobs::campaign::sampling::{Distribution, Mode};
/// use rpfc_sim::{batch::Exec, controllers::ControllerKind, jobs::envelope::Envelope};
/// use rpfc_sim::scenario::Scenario;
/// let e = Envelope {
///     scenario: Scenario::load("fig2").unwrap(),
///     seed: 1,
///     mode: Mode::MonteCarlo { samples: 2, distribution: Distribution::Uniform },
///     controllers: vec![ControllerKind::PfcNdo],
///     mach: vec![2.0, 3.0],
///     altitude: vec![6096.0],
///     shard: None,
///     equal_noise: false,
///     margins: false,
///     margins_loop: Default::default(),
/// };
/// let rows = e.run(&Exec::threads(Some(1)), &AtomicUsize::new(0)).unwrap();
/// assert_eq!(rows.len(), 2);
/// assert_eq!((rows[1].mach, rows[1].runs), (3.0, 2));
/// ```
#[derive(Debug, Clone)]
pub struct Envelope {
    /// The scenario (its uncertainties and disturbances are the bounds at every point).
    pub scenario: Scenario,
    /// Seed.
    pub seed: u64,
    /// The runs of each point.
    pub mode: Mode,
    /// Controllers (each once).
    pub controllers: Vec<ControllerKind>,
    /// The Mach values (x of the grid).
    pub mach: Vec<f64>,
    /// The altitudes (m, y of the grid).
    pub altitude: Vec<f64>,
    /// `Some((K, N))`: only shard K of N of the grid points (0-based K).
    pub shard: Option<(usize, usize)>,
    /// Give IOL + ESO the same measurement noise as the others.
    pub equal_noise: bool,
    /// Also the stability margins at every point ([`margins`]).
    pub margins: bool,
    /// Where the loop of those margins is broken (`--loop`; the plant input by default).
    pub margins_loop: crate::analysis::breaks::BreakPoint,
}

/// One grid point, set up once: its condition, its campaign, its trim.
struct Point {
    mach: f64,
    altitude: f64,
    campaign: Campaign,
    trim_feasible: bool,
    margins: Option<Vec<margins::PointCheck>>,
}

impl Envelope {
    /// Grid points.
    pub fn points(&self) -> usize {
        self.mach.len() * self.altitude.len()
    }

    /// `(mach, altitude)` of grid point `g`.
    pub fn condition(&self, g: usize) -> (f64, f64) {
        let n = self.altitude.len().max(1);
        (self.mach[g / n], self.altitude[g % n])
    }

    /// The grid points `[first, end)` this envelope (or shard) flies.
    pub fn point_range(&self) -> [usize; 2] {
        match self.shard {
            Some((k, n)) => shard_range(self.points(), k, n),
            None => [0, self.points()],
        }
    }

    /// The campaign of grid point `g` (the scenario at its condition, this envelope's seed,
    /// runs, controllers and noise setting).
    pub fn campaign_at(&self, g: usize) -> Result<Campaign, BatchError> {
        let (mach, altitude) = self.condition(g);
        Ok(Campaign { scenario: scenario_at(&self.scenario, mach, altitude)?, ..self.base_campaign() })
    }

    fn base_campaign(&self) -> Campaign {
        Campaign {
            scenario: self.scenario.clone(),
            seed: self.seed,
            mode: self.mode,
            controllers: self.controllers.clone(),
            shard: None,
            equal_noise: self.equal_noise,
            vary: Vec::new(),
        }
    }

    /// Check the settings (the campaign's, the grid, the shard, every point's condition).
    pub fn validate(&self) -> Result<(), BatchError> {
        self.base_campaign().validate()?;
        if self.scenario.flight.as_ref().is_some_and(|f| f.is_profile()) {
            return Err(invalid(
                "scenario",
                &self.scenario.name,
                "a scenario without a [flight] profile (an envelope flies each grid point at a fixed condition)",
            ));
        }
        for (field, axis) in [("mach", &self.mach), ("altitude", &self.altitude)] {
            if axis.is_empty() {
                return Err(invalid(field, "(none)", "at least one value"));
            }
        }
        if self.points() > MAX_POINTS {
            return Err(invalid("grid points", self.points(), &format!("at most {MAX_POINTS}")));
        }
        for (field, axis) in [("mach", &self.mach), ("altitude", &self.altitude)] {
            if axis.len() > MAX_AXIS || axis.windows(2).any(|w| w[0].total_cmp(&w[1]).is_ge()) {
                return Err(invalid(field, format!("{axis:?}"), &format!("increasing values, at most {MAX_AXIS}")));
            }
        }
        crate::batch::shards::check_spec(self.shard, self.points(), "grid points")?;
        for &m in &self.mach {
            scenario_at(&self.scenario, m, self.altitude[0])?;
        }
        for &h in &self.altitude {
            scenario_at(&self.scenario, self.mach[0], h)?;
        }
        Ok(())
    }

    /// The manifest of this envelope (or shard); digests filled in when written.
    pub fn manifest(&self) -> EnvelopeManifest {
        let c = self.base_campaign().manifest();
        EnvelopeManifest {
            scenario: c.scenario,
            scenario_toml: c.scenario_toml,
            seed: self.seed,
            mode: self.mode,
            controllers: c.controllers,
            bounds: c.bounds,
            mach: self.mach.clone(),
            altitude: self.altitude.clone(),
            points: self.point_range(),
            shard: self.shard.map(|(k, n)| [k, n]),
            equal_noise: self.equal_noise,
            margins: self.margins,
            margins_loop: self.margins_loop.name().to_string(),
            rpfc_version: crate::jobs::campaign::manifest::RPFC_VERSION.to_string(),
            digests: Default::default(),
        }
    }

    fn setup(&self, [first, end]: [usize; 2], exec: &Exec) -> Result<Vec<Point>, BatchError> {
        let mut set = (first..end)
            .map(|g| {
                let campaign = self.campaign_at(g)?;
                let (mach, altitude) = self.condition(g);
                Ok(Point { mach, altitude, trim_feasible: trim_feasible(&campaign.scenario), campaign, margins: None })
            })
            .collect::<Result<Vec<_>, BatchError>>()?;
        if self.margins {
            let scenarios: Vec<&Scenario> = set.iter().map(|p| &p.campaign.scenario).collect();
            let corners = matches!(self.mode, Mode::Corners);
            let m = margins::point_margins(&scenarios, &self.controllers, corners, self.margins_loop, exec)?;
            for (p, m) in set.iter_mut().zip(m) {
                p.margins = Some(m);
            }
        }
        Ok(set)
    }

    /// Fly the points `[first, end)`, handing each point's rows (in controller order) to
    /// `sink` as soon as its last run is in.
    fn fly(
        &self,
        points: [usize; 2],
        exec: &Exec,
        progress: &AtomicUsize,
        mut sink: impl FnMut(Vec<EnvelopeRow>) -> Result<(), BatchError>,
    ) -> Result<(), BatchError> {
        let set = self.setup(points, exec)?;
        let per = self.mode.total();
        let first = points[0];
        let mut stats = Stats::new(&self.controllers);
        for_each_ordered(
            exec,
            [points[0] * per, points[1] * per],
            progress,
            |i| set[i / per - first].campaign.run_one(i % per),
            |i, rows| {
                rows.iter().for_each(|r| stats.push(r));
                if i % per == per - 1 {
                    let p = &set[i / per - first];
                    let summaries = std::mem::replace(&mut stats, Stats::new(&self.controllers))
                        .summaries()
                        .map_err(crate::jobs::campaign::values::spill_err)?;
                    let m = p.margins.as_deref().map(|m| (self.margins_loop, m));
                    sink(EnvelopeRow::of_point(p.mach, p.altitude, p.trim_feasible, &self.controllers, summaries, m))?;
                }
                Ok(())
            },
        )
    }

    /// Fly the envelope (or shard), keeping the rows (point-major, controllers in order).
    pub fn run(&self, exec: &Exec, progress: &AtomicUsize) -> Result<Vec<EnvelopeRow>, BatchError> {
        self.validate()?;
        let mut out = Vec::new();
        self.fly(self.point_range(), exec, progress, |rows| {
            out.extend(rows);
            Ok(())
        })?;
        Ok(out)
    }

    /// Fly the envelope (or shard) into `staged`: `envelope.csv` streamed point by point,
    /// then the heatmaps, `summary.md` and `envelope.json`. Returns the rows; commit
    /// `staged` afterwards.
    pub fn run_into(
        &self,
        staged: &StagedDir,
        exec: &Exec,
        progress: &AtomicUsize,
    ) -> Result<Vec<EnvelopeRow>, BatchError> {
        self.validate()?;
        let mut out = EnvelopeWriter::new(staged, self.manifest(), &self.controllers)?;
        self.fly(self.point_range(), exec, progress, |rows| rows.iter().try_for_each(|r| out.push(r)))?;
        out.finish()
    }

    /// The envelope a manifest describes (the whole grid, not the shard).
    pub fn from_manifest(m: &EnvelopeManifest) -> Result<Self, String> {
        if !crate::jobs::campaign::manifest::is_plain_name(&m.scenario) {
            return Err(format!(
                "scenario = {:?}: expected a plain name (no '/', '\\', '..' or control characters)",
                m.scenario.chars().take(60).collect::<String>()
            ));
        }
        let scenario = Scenario::from_toml(&m.scenario_toml, "scenario_toml", &m.scenario)
            .map_err(|e| format!("scenario_toml: {e}"))?;
        let mut controllers = Vec::with_capacity(m.controllers.len());
        for name in &m.controllers {
            controllers.push(name.parse::<ControllerKind>().map_err(|e| format!("controllers: {e}"))?);
        }
        Ok(Self {
            scenario,
            seed: m.seed,
            mode: m.mode,
            controllers,
            mach: m.mach.clone(),
            altitude: m.altitude.clone(),
            shard: m.shard.map(|[k, n]| (k, n)),
            equal_noise: m.equal_noise,
            margins: m.margins,
            margins_loop: m
                .margins_loop
                .parse()
                .map_err(|_| format!("margins_loop = {:?}: not a break point name", m.margins_loop))?,
        })
    }

    /// Fly grid point `g` again (for the merge's check).
    pub(crate) fn fly_point(&self, g: usize) -> Result<Vec<EnvelopeRow>, BatchError> {
        let mut out = Vec::new();
        let exec = Exec::threads(None);
        self.fly([g, g + 1], &exec, &AtomicUsize::new(0), |rows| {
            out = rows;
            Ok(())
        })?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests;
