//! The C parameter structs of the four controllers, their defaults (the paper's) and the
//! core controllers they build. A value out of range builds nothing (the init function
//! returns `RPFC_ERR_PARAM`): the core's constructors check their own parameters, the
//! functions here check what only the C structs have (counts, 0/1 flags, the design
//! condition).

use rpfc_core::control::{BaseFunctions, CoincidencePoints, IolEso, IolEsoParams, Pfc, PfcParams, Sdre, SdreParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::schedule::MachTable;
use rpfc_core::{Airframe, AirframeParams};

/// Parameters of the PFC + NDO controller (the paper's values by default).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RpfcPfcNdoParams {
    /// Control period Ts (s). Default 0.01.
    pub ts: f64,
    /// Settling time of the reference trajectory T_r (s). Default 0.2.
    pub rise_time: f64,
    /// Coincidence points (control periods), strictly increasing. Default {7, 8}.
    pub coincidence: [u16; 8],
    /// How many of `coincidence` are used (1 to 8). Default 2.
    pub n_coincidence: u32,
    /// Number of base functions N_b (1 step, 2 + ramp, 3 + parabola). Default 1.
    pub base_functions: u32,
    /// NDO gains l = diag(l_alpha, l_q, l_delta) (1/s). Default {20, 30, 40}.
    pub ndo_gains: [f64; 3],
    /// Soft limit of the command (deg). Default 20.
    pub u_limit: f64,
    /// Mach number of the airframe model. Default 3.
    pub mach: f64,
    /// Flight speed (m/s). Default 947.6.
    pub speed: f64,
    /// Air density (kg/m^3). Default 0.654.
    pub rho: f64,
    /// Geometric altitude (m), in [-2000, 32161]: with `use_atmosphere`, the design
    /// condition is `mach` at this altitude of the ICAO standard atmosphere. Default 6096
    /// (20 000 ft, the paper's).
    pub altitude: f64,
    /// Rise time `T_r` over Mach: `[mach, T_r (s)]` points, Mach strictly increasing,
    /// interpolated linearly and clamped at the ends (the first `n_rise_time_table`
    /// are used). Default: none.
    pub rise_time_table: [[f64; 2]; 8],
    /// How many points of `rise_time_table` are used (0 to 8; 0: `rise_time` at every
    /// Mach). With points, `rise_time` is ignored: `T_r` starts at the table's value at
    /// `mach` and follows the Mach number told by the schedule function. Default 0.
    pub n_rise_time_table: u32,
    /// 0: the design model at `mach`, `speed`, `rho` as given (the paper's Table 1 by
    /// default); 1: `speed = mach a(altitude)` and `rho = rho(altitude)` from the standard
    /// atmosphere (`speed` and `rho` ignored). Default 0.
    pub use_atmosphere: u32,
    /// Known delay of the command at the plant input that PFC (and its NDO) compensate
    /// (s), in [0, 8 ts]: the state is predicted over the commands already issued and
    /// the NDO uses the command the plant received. Default 0 (the paper's PFC).
    pub model_delay: f64,
}

/// Parameters of plain PFC: those of PFC + NDO, `ndo_gains` unused.
pub type RpfcPfcParams = RpfcPfcNdoParams;

/// The airframe model a controller is designed on (SDRE, IOL + ESO; PFC's struct has the
/// same fields inline): the paper's Table 1 at Mach 3, 6096 m by default.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RpfcDesign {
    /// Mach number of the airframe model. Default 3.
    pub mach: f64,
    /// Flight speed (m/s). Default 947.6.
    pub speed: f64,
    /// Air density (kg/m^3). Default 0.654.
    pub rho: f64,
    /// Geometric altitude (m), in [-2000, 32161], used with `use_atmosphere`. Default 6096.
    pub altitude: f64,
    /// 0: the model at `mach`, `speed`, `rho` as given; 1: `speed = mach a(altitude)` and
    /// `rho = rho(altitude)` from the standard atmosphere (`speed`, `rho` ignored). Default 0.
    pub use_atmosphere: u32,
}

/// Parameters of the SDRE controller (the paper's values by default).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RpfcSdreParams {
    /// State weights Q = diag(q) (1/deg^2, s^2/deg^2, 1/deg^2). Default {100, 4, 1}.
    pub q: [f64; 3],
    /// Input weight R (1/deg^2). Default 10.
    pub r: f64,
    /// Soft limit of the command (deg). Default 20.
    pub u_limit: f64,
    /// 1: warm-start each period's Riccati solve from the last solution; 0: solve from
    /// scratch. Default 1.
    pub warm_start: u32,
    /// The design model.
    pub design: RpfcDesign,
}

/// Parameters of the IOL + ESO controller (rpfc's reading of the paper by default).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RpfcIolEsoParams {
    /// Control period Ts (s). Default 0.01.
    pub ts: f64,
    /// Tracking-error bandwidth omega_c (rad/s). Default 10.
    pub control_bandwidth: f64,
    /// Extended-state-observer bandwidth omega_o (rad/s). Default 100.
    pub observer_bandwidth: f64,
    /// Reference prefilter bandwidth omega_f (rad/s). Default 20.
    pub prefilter_bandwidth: f64,
    /// Soft limit of the command (deg). Default 20.
    pub u_limit: f64,
    /// 1: anti-windup (the prefilter restarts from the ESO's estimate when the law asks
    /// for more than `u_limit`); 0: none. Default 1.
    pub anti_windup: u32,
    /// The design model.
    pub design: RpfcDesign,
}

/// A 0/1 flag of a parameter struct.
fn flag(v: u32) -> Option<bool> {
    match v {
        0 => Some(false),
        1 => Some(true),
        _ => None,
    }
}

impl RpfcDesign {
    /// The paper's condition (Table 1).
    fn paper() -> Self {
        let a = AirframeParams::default();
        Self { mach: a.mach, speed: a.v, rho: a.rho, altitude: 6096.0, use_atmosphere: 0 }
    }

    /// The design model, `None` when a value is out of range or the model's gains
    /// (K1, K2, b2) are not finite and non-zero.
    fn airframe(&self) -> Option<Airframe> {
        let base = AirframeParams { mach: self.mach, v: self.speed, rho: self.rho, ..AirframeParams::default() };
        let params = if flag(self.use_atmosphere)? {
            base.at_condition(self.mach, self.altitude)?
        } else if [self.mach, self.speed, self.rho].iter().all(|v| v.is_finite() && *v > 0.0) {
            base
        } else {
            return None;
        };
        let af = Airframe::new(params);
        [af.k1(), af.k2(), af.b2()].iter().all(|v| v.is_finite() && *v != 0.0).then_some(af)
    }
}

/// The paper's PFC (+ NDO) parameters.
pub(crate) fn pfc_defaults() -> RpfcPfcNdoParams {
    let p = PfcParams::default();
    let d = RpfcDesign::paper();
    let mut coincidence = [0u16; 8];
    for (slot, h) in coincidence.iter_mut().zip(p.coincidence.as_slice()) {
        *slot = *h;
    }
    RpfcPfcNdoParams {
        ts: p.ts,
        rise_time: p.rise_time,
        coincidence,
        n_coincidence: p.coincidence.as_slice().len() as u32,
        base_functions: p.base_functions.count() as u32,
        ndo_gains: NdoParams::default().gains,
        u_limit: p.u_limit,
        mach: d.mach,
        speed: d.speed,
        rho: d.rho,
        altitude: d.altitude,
        rise_time_table: [[0.0; 2]; 8],
        n_rise_time_table: 0,
        use_atmosphere: d.use_atmosphere,
        model_delay: p.model_delay,
    }
}

/// PFC, with the NDO or without.
fn pfc(p: &RpfcPfcNdoParams, ndo: bool) -> Option<Pfc> {
    let coincidence = CoincidencePoints::new(p.coincidence.get(..p.n_coincidence as usize)?).ok()?;
    let base_functions = BaseFunctions::from_count(p.base_functions).ok()?;
    let design =
        RpfcDesign { mach: p.mach, speed: p.speed, rho: p.rho, altitude: p.altitude, use_atmosphere: p.use_atmosphere };
    let airframe = design.airframe()?;
    let table = match p.n_rise_time_table {
        0 => None,
        n => Some(MachTable::new("rise_time_table", p.rise_time_table.get(..n as usize)?).ok()?),
    };
    let rise_time = table.map_or(p.rise_time, |t| t.at(p.mach));
    let params =
        PfcParams { ts: p.ts, rise_time, coincidence, base_functions, u_limit: p.u_limit, model_delay: p.model_delay };
    let ndo = ndo.then_some(NdoParams { gains: p.ndo_gains, ts: p.ts });
    let mut c = Pfc::new(airframe, params, ndo).ok()?;
    c.set_rise_time_schedule(table);
    Some(c)
}

/// Plain PFC.
pub(crate) fn build_pfc(p: &RpfcPfcParams) -> Option<Pfc> {
    pfc(p, false)
}

/// PFC + NDO.
pub(crate) fn build_pfc_ndo(p: &RpfcPfcNdoParams) -> Option<Pfc> {
    pfc(p, true)
}

/// The paper's SDRE parameters.
pub(crate) fn sdre_defaults() -> RpfcSdreParams {
    let p = SdreParams::default();
    RpfcSdreParams { q: p.q, r: p.r, u_limit: p.u_limit, warm_start: p.warm_start.into(), design: RpfcDesign::paper() }
}

/// SDRE.
pub(crate) fn build_sdre(p: &RpfcSdreParams) -> Option<Sdre> {
    let params = SdreParams { q: p.q, r: p.r, u_limit: p.u_limit, warm_start: flag(p.warm_start)? };
    Sdre::new(p.design.airframe()?, params).ok()
}

/// The default IOL + ESO parameters.
pub(crate) fn iol_eso_defaults() -> RpfcIolEsoParams {
    let p = IolEsoParams::default();
    RpfcIolEsoParams {
        ts: p.ts,
        control_bandwidth: p.control_bandwidth,
        observer_bandwidth: p.observer_bandwidth,
        prefilter_bandwidth: p.prefilter_bandwidth,
        u_limit: p.u_limit,
        anti_windup: p.anti_windup.into(),
        design: RpfcDesign::paper(),
    }
}

/// IOL + ESO.
pub(crate) fn build_iol_eso(p: &RpfcIolEsoParams) -> Option<IolEso> {
    let params = IolEsoParams {
        ts: p.ts,
        control_bandwidth: p.control_bandwidth,
        observer_bandwidth: p.observer_bandwidth,
        prefilter_bandwidth: p.prefilter_bandwidth,
        anti_windup: flag(p.anti_windup)?,
        u_limit: p.u_limit,
    };
    IolEso::new(p.design.airframe()?, params).ok()
}
