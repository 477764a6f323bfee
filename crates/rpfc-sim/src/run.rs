//! One run, assembled: THE place where a run's controller, its measurement-noise stream
//! and levels, its truth plant and its online metrics are put together and flown through
//! the closed loop (which adds the scenario's hardware, [`crate::scenario::Scenario::hardware`],
//! and flight condition). Every job that flies a run goes through [`Run`]: `rpfc run` and
//! `compare` ([`crate::jobs::fly`]), campaigns and envelopes, the report's runs, timing,
//! comparisons and the Python package.
//!
//! The defaults are `rpfc run`'s: the scenario's truth plant, noise stream `(seed,
//! noise.stream)`, the controller's own noise levels ([`ControllerKind::noise_std`]); a
//! campaign run replaces the plant (its draw) and the stream (`2 i + 1`), `--equal-noise`
//! the levels, and a study may wrap the controller ([`Run::map_controller`]).
//!
//! Layer: above the closed loop and the metrics; it imports the world, the scenario, the
//! controllers, the closed loop and the metrics, nothing above them.
//!
//! ```
//! use rpfc_sim::{controllers::ControllerKind, run::Run, scenario::Scenario};
//! let sc = Scenario::load("fig2").unwrap();
//! let flown = Run::new(&sc, ControllerKind::PfcNdo, sc.seed).unwrap().fly(&mut ());
//! assert!(!flown.metrics.diverged);
//! ```

use rpfc_core::control::ParamError;
use rpfc_core::Controller;

use crate::closed_loop::{simulate_into, Recorder, RunEnd, RunOutput};
use crate::controllers::{AnyController, ControllerKind};
use crate::metrics::{Metrics, Online};
use crate::plant::Plant;
use crate::scenario::Scenario;
use crate::sensor::NoiseStream;

/// A run ready to fly (see the module docs for its defaults).
#[derive(Debug, Clone)]
pub struct Run<'a, C = AnyController> {
    scenario: &'a Scenario,
    kind: ControllerKind,
    seed: u64,
    controller: C,
    plant: Plant,
    noise: NoiseStream,
    noise_std: [f64; 3],
}

/// A run flown: its metrics (computed online), how it ended, and the controller as it
/// ended.
#[derive(Debug, Clone)]
pub struct Flown<C = AnyController> {
    /// The metrics of the run (named after the controller, with the run's seed).
    pub metrics: Metrics,
    /// How the run ended, and the controller's telemetry then.
    pub end: RunEnd,
    /// The controller after the run.
    pub controller: C,
}

impl<'a> Run<'a> {
    /// `kind` built from `scenario`, flown with noise seed `seed`: the scenario's truth
    /// plant, noise stream `(seed, noise.stream)`, the controller's own noise levels.
    pub fn new(scenario: &'a Scenario, kind: ControllerKind, seed: u64) -> Result<Self, ParamError> {
        Ok(Self {
            scenario,
            kind,
            seed,
            controller: kind.build(scenario)?,
            plant: scenario.plant(),
            noise: NoiseStream::new(seed, scenario.noise.stream),
            noise_std: kind.noise_std(scenario),
        })
    }
}

impl<'a, C: Controller> Run<'a, C> {
    /// Fly another truth plant (a campaign's draw); the metrics' trim checks are its own.
    pub fn with_plant(mut self, plant: Plant) -> Self {
        self.plant = plant;
        self
    }

    /// Draw the measurement noise from `noise` (a campaign run's stream `2 i + 1`).
    pub fn with_noise(mut self, noise: NoiseStream) -> Self {
        self.noise = noise;
        self
    }

    /// With `equal`, every controller gets the scenario's noise levels (IOL + ESO's
    /// `noise.iol_eso_alpha` ignored: `--equal-noise`).
    pub fn with_equal_noise(mut self, equal: bool) -> Self {
        if equal {
            self.noise_std = self.scenario.noise.std();
        }
        self
    }

    /// Wrap the controller (a study's variant: the reference frozen, the steps timed).
    pub fn map_controller<D: Controller>(self, f: impl FnOnce(C) -> D) -> Run<'a, D> {
        let Self { scenario, kind, seed, controller, plant, noise, noise_std } = self;
        Run { scenario, kind, seed, controller: f(controller), plant, noise, noise_std }
    }

    /// Fly it: every recorded instant goes to the online metrics and to `recorder`.
    pub fn fly(self, recorder: &mut impl Recorder) -> Flown<C> {
        let Self { scenario, kind, seed, mut controller, plant, mut noise, noise_std } = self;
        let mut online = Online::for_plant(scenario, &plant);
        let end = simulate_into(scenario, &plant, &mut controller, noise_std, &mut noise, &mut (&mut online, recorder));
        Flown { metrics: online.finish(kind.name(), seed, &end), end, controller }
    }

    /// Fly it keeping every sample: the run and its metrics.
    pub fn fly_traced(self) -> (RunOutput, Metrics) {
        let mut samples = Vec::with_capacity(self.scenario.steps().min(1 << 16));
        let flown = self.fly(&mut samples);
        (RunOutput { samples, termination: flown.end.termination, telemetry: flown.end.telemetry }, flown.metrics)
    }
}

/// `kind` on `scenario` with noise seed `seed` ([`Run::new`]'s defaults), every sample
/// kept: the run and its metrics.
pub fn traced(scenario: &Scenario, kind: ControllerKind, seed: u64) -> Result<(RunOutput, Metrics), ParamError> {
    Ok(Run::new(scenario, kind, seed)?.fly_traced())
}
