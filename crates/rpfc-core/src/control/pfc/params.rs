//! PFC's parameters: the coincidence points, the base functions, [`PfcParams`].

use crate::error::ParamError;

/// Most coincidence points a PFC accepts.
pub const MAX_COINCIDENCE_POINTS: usize = 8;
/// Largest coincidence point (in control periods), which bounds the work per step.
pub const MAX_HORIZON: u16 = 200;

/// A strictly increasing set of coincidence points `H = {h_1 < h_2 < ...}`, each in
/// `1..=MAX_HORIZON` control periods. The paper: `{7, 8}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoincidencePoints {
    points: [u16; MAX_COINCIDENCE_POINTS],
    len: usize,
}

impl CoincidencePoints {
    /// Validate and store the points.
    ///
    /// ```
    /// use rpfc_core::control::CoincidencePoints;
    /// assert!(CoincidencePoints::new(&[7, 8]).is_ok());
    /// assert!(CoincidencePoints::new(&[8, 7]).is_err());
    /// ```
    pub fn new(points: &[u16]) -> Result<Self, ParamError> {
        let field = "pfc.coincidence";
        if points.is_empty() || points.len() > MAX_COINCIDENCE_POINTS {
            return Err(ParamError {
                field,
                value: points.len() as f64,
                expected: "between 1 and 8 coincidence points",
            });
        }
        let mut out = [0u16; MAX_COINCIDENCE_POINTS];
        let mut last = 0u16;
        for (slot, &h) in out.iter_mut().zip(points) {
            if !(1..=MAX_HORIZON).contains(&h) {
                return Err(ParamError { field, value: h as f64, expected: "points in 1..=200 control periods" });
            }
            if h <= last {
                return Err(ParamError { field, value: h as f64, expected: "strictly increasing points" });
            }
            *slot = h;
            last = h;
        }
        Ok(Self { points: out, len: points.len() })
    }

    /// The points.
    pub fn as_slice(&self) -> &[u16] {
        self.points.get(..self.len).unwrap_or(&[])
    }

    /// The largest point.
    pub fn max(&self) -> u16 {
        self.as_slice().last().copied().unwrap_or(1)
    }
}

impl Default for CoincidencePoints {
    fn default() -> Self {
        let mut points = [0u16; MAX_COINCIDENCE_POINTS];
        points[0] = 7;
        points[1] = 8;
        Self { points, len: 2 }
    }
}

/// Which base functions span the command over the horizon (eq 9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BaseFunctions {
    /// `f_1 = 1` (N_b = 1; the paper's choice).
    #[default]
    Step,
    /// `f_1 = 1, f_2 = i` (N_b = 2).
    Ramp,
    /// `f_1 = 1, f_2 = i, f_3 = i^2` (N_b = 3).
    Parabola,
}

impl BaseFunctions {
    /// From the count N_b (1 to 3).
    pub fn from_count(n: u32) -> Result<Self, ParamError> {
        match n {
            1 => Ok(Self::Step),
            2 => Ok(Self::Ramp),
            3 => Ok(Self::Parabola),
            _ => Err(ParamError { field: "pfc.base_functions", value: n as f64, expected: "1, 2 or 3" }),
        }
    }

    /// N_b.
    pub fn count(self) -> usize {
        match self {
            Self::Step => 1,
            Self::Ramp => 2,
            Self::Parabola => 3,
        }
    }
}

/// PFC parameters. Defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PfcParams {
    /// Control period `Ts` (s). The paper: 0.01.
    pub ts: f64,
    /// Settling time of the reference trajectory `T_r` (s); `β = e^{-Ts/T_r}`. The paper: 0.2.
    pub rise_time: f64,
    /// Coincidence points (control periods). The paper: {7, 8}.
    pub coincidence: CoincidencePoints,
    /// Base functions. The paper: the step.
    pub base_functions: BaseFunctions,
    /// Soft limit of the command `|u| <= u_limit` (deg). The paper: 20.
    pub u_limit: f64,
    /// Known delay between the command's computation and its effect at the plant input
    /// (s), in `[0, MAX_DELAY_PERIODS Ts]`, any value (computation, transport, or a
    /// measurement age added to it): the prediction starts from the state predicted at
    /// `t + model_delay` over the commands already issued, and the NDO uses the command
    /// applied at the plant (see the module docs). 0 (the paper's): no compensation,
    /// the controller exactly as without it.
    pub model_delay: f64,
}

impl Default for PfcParams {
    fn default() -> Self {
        Self {
            ts: 0.01,
            rise_time: 0.2,
            coincidence: CoincidencePoints::default(),
            base_functions: BaseFunctions::Step,
            u_limit: 20.0,
            model_delay: 0.0,
        }
    }
}
