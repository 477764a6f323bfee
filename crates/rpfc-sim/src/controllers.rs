//! The controllers a scenario can fly, by name, built from the scenario's settings.

use std::fmt;
use std::str::FromStr;

use rpfc_core::control::{InternalState, IolEso, ParamError, Pfc, Sdre, StateEntry, StateError, StateVector};
use rpfc_core::{Controller, Measurement, Reference, Telemetry};

use crate::scenario::Scenario;

/// A controller by name: `pfc`, `pfc-ndo`, `sdre`, `iol-eso`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ControllerKind {
    /// Plain PFC (eqs 9-21).
    Pfc,
    /// The paper's robust PFC + NDO.
    PfcNdo,
    /// SDRE with the Riccati equation solved online.
    Sdre,
    /// Input-output linearization with an extended state observer.
    IolEso,
}

impl ControllerKind {
    /// Every controller, in the paper's order.
    pub const ALL: [ControllerKind; 4] =
        [ControllerKind::Pfc, ControllerKind::PfcNdo, ControllerKind::Sdre, ControllerKind::IolEso];

    /// The CLI / file name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pfc => "pfc",
            Self::PfcNdo => "pfc-ndo",
            Self::Sdre => "sdre",
            Self::IolEso => "iol-eso",
        }
    }

    /// A label for plots and tables.
    pub fn label(self) -> &'static str {
        match self {
            Self::Pfc => "PFC",
            Self::PfcNdo => "PFC + NDO",
            Self::Sdre => "SDRE",
            Self::IolEso => "IOL + ESO",
        }
    }

    /// One line on what the controller is (for `--help`).
    pub fn description(self) -> &'static str {
        match self {
            Self::Pfc => "predictive functional control on the nominal model (eqs 9-21); no disturbance estimate",
            Self::PfcNdo => "the paper's robust PFC with the nonlinear disturbance observer (eqs 9-25)",
            Self::Sdre => "state-dependent Riccati equation controller, CARE solved online every period",
            Self::IolEso => "input-output linearization with an extended state observer (the paper's fourth)",
        }
    }

    /// The valid names, comma separated.
    pub fn valid_names() -> String {
        Self::ALL.iter().map(|k| k.name()).collect::<Vec<_>>().join(", ")
    }

    /// `true` for controllers with a disturbance observer (`d_hat` columns filled).
    pub fn has_ndo(self) -> bool {
        matches!(self, Self::PfcNdo)
    }

    /// Build the controller from a scenario's settings.
    pub fn build(self, scenario: &Scenario) -> Result<AnyController, ParamError> {
        let af = scenario.nominal_airframe();
        let pfc = |ndo| -> Result<Pfc, ParamError> {
            let mut c = Pfc::new(af, scenario.pfc_params(), ndo)?;
            let mut s = scenario.pfc_schedule();
            if !c.has_ndo() {
                s.ndo_gains = None;
            }
            c.set_schedule(s)?;
            Ok(c)
        };
        Ok(match self {
            Self::Pfc => AnyController::Pfc(pfc(None)?),
            Self::PfcNdo => AnyController::Pfc(pfc(Some(scenario.ndo_params()))?),
            Self::Sdre => {
                let mut c = Sdre::new(af, scenario.sdre_params())?;
                c.set_schedule(scenario.sdre_schedule())?;
                AnyController::Sdre(c)
            }
            Self::IolEso => {
                let mut c = IolEso::new(af, scenario.iol_eso_params())?;
                c.set_schedule(scenario.iol_eso_schedule())?;
                AnyController::IolEso(c)
            }
        })
    }

    /// The known delay of its command (s) the controller is designed for in `scenario`:
    /// `[pfc] model_delay` for PFC and PFC + NDO, 0 for the others.
    pub fn model_delay(self, scenario: &Scenario) -> f64 {
        match self {
            Self::Pfc | Self::PfcNdo => scenario.pfc.model_delay,
            Self::Sdre | Self::IolEso => 0.0,
        }
    }

    /// The measurement-noise standard deviations this controller gets in `scenario`
    /// (the paper's IOL + ESO exception applies to IOL + ESO only).
    pub fn noise_std(self, scenario: &Scenario) -> [f64; 3] {
        let mut std = scenario.noise.std();
        if let (Self::IolEso, Some(alpha)) = (self, scenario.noise.iol_eso_alpha) {
            std[0] = alpha;
        }
        std
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown controller name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown controller '{0}' (valid: {valid})", valid = ControllerKind::valid_names())]
pub struct UnknownController(pub String);

impl FromStr for ControllerKind {
    type Err = UnknownController;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.iter().copied().find(|k| k.name() == s).ok_or_else(|| UnknownController(s.to_string()))
    }
}

/// Any of the controllers, statically dispatched.
// the variants differ by their schedules' grids (a few KB): built once per run, never
// copied in the loop, so boxing would buy nothing but an allocation
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum AnyController {
    /// PFC or PFC + NDO.
    Pfc(Pfc),
    /// SDRE.
    Sdre(Sdre),
    /// IOL + ESO.
    IolEso(IolEso),
}

impl Controller for AnyController {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        match self {
            Self::Pfc(c) => c.update(t, meas, reference),
            Self::Sdre(c) => c.update(t, meas, reference),
            Self::IolEso(c) => c.update(t, meas, reference),
        }
    }
    fn reset(&mut self) {
        match self {
            Self::Pfc(c) => c.reset(),
            Self::Sdre(c) => c.reset(),
            Self::IolEso(c) => c.reset(),
        }
    }
    fn telemetry(&self) -> Telemetry {
        match self {
            Self::Pfc(c) => c.telemetry(),
            Self::Sdre(c) => c.telemetry(),
            Self::IolEso(c) => c.telemetry(),
        }
    }
    fn schedule(&mut self, air: &rpfc_core::schedule::AirData) {
        match self {
            Self::Pfc(c) => c.schedule(air),
            Self::Sdre(c) => c.schedule(air),
            Self::IolEso(c) => c.schedule(air),
        }
    }
}

impl InternalState for AnyController {
    fn state_layout(&self) -> &'static [StateEntry] {
        match self {
            Self::Pfc(c) => c.state_layout(),
            Self::Sdre(c) => c.state_layout(),
            Self::IolEso(c) => c.state_layout(),
        }
    }
    fn export_state(&self) -> Option<StateVector> {
        match self {
            Self::Pfc(c) => c.export_state(),
            Self::Sdre(c) => c.export_state(),
            Self::IolEso(c) => c.export_state(),
        }
    }
    fn import_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        match self {
            Self::Pfc(c) => c.import_state(state),
            Self::Sdre(c) => c.import_state(state),
            Self::IolEso(c) => c.import_state(state),
        }
    }
}
