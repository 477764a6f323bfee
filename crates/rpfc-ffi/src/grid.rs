//! Gain scheduling of every real tunable parameter over Mach x altitude: [`RpfcGrid`]
//! and the `_set_grid` functions (one per controller). Additive: the parameter structs
//! and the eight functions of each controller are unchanged.

use rpfc_core::control::{IolEso, IolEsoSchedule, Pfc, PfcSchedule, Sdre, SdreSchedule};
use rpfc_core::schedule::{Grid, MAX_GRID_NODES, MAX_GRID_WIDTH, MAX_TABLE_POINTS};

use crate::{api, RpfcIolEso, RpfcPfc, RpfcPfcNdo, RpfcSdre, RPFC_ERR_NULL, RPFC_ERR_PARAM};

/// Key: PFC's rise time `T_r` (s), 1 number per point (PFC, PFC + NDO).
pub const RPFC_KEY_PFC_RISE_TIME: u32 = 1;
/// Key: the NDO's gains `[l_alpha, l_q, l_delta]` (1/s), 3 numbers per point (PFC + NDO).
pub const RPFC_KEY_NDO_GAINS: u32 = 2;
/// Key: SDRE's state weights `q`, 3 numbers per point.
pub const RPFC_KEY_SDRE_Q: u32 = 3;
/// Key: SDRE's input weight `R`, 1 number per point.
pub const RPFC_KEY_SDRE_R: u32 = 4;
/// Key: IOL + ESO's tracking-error bandwidth ω_c (rad/s), 1 number per point.
pub const RPFC_KEY_IOL_ESO_CONTROL_BANDWIDTH: u32 = 5;
/// Key: IOL + ESO's observer bandwidth ω_o (rad/s), 1 number per point.
pub const RPFC_KEY_IOL_ESO_OBSERVER_BANDWIDTH: u32 = 6;
/// Key: IOL + ESO's prefilter bandwidth ω_f (rad/s), 1 number per point.
pub const RPFC_KEY_IOL_ESO_PREFILTER_BANDWIDTH: u32 = 7;

/// A parameter over Mach x altitude: bilinear between the points, clamped at the edges,
/// exact at a point. The first `n_mach` Mach numbers (1 to 8, > 0, strictly increasing)
/// and the first `n_altitude` altitudes (m; 0 to 8, strictly increasing; 0: one altitude,
/// a table over Mach), at most 32 points in all (`n_mach * max(n_altitude, 1)`), and
/// `width` numbers (> 0) per point (1, or 3 for the NDO's gains and SDRE's `q`) in
/// `values`, altitude-major: point `(i_alt, i_mach)` starts at
/// `(i_alt * n_mach + i_mach) * width`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RpfcGrid {
    /// Mach numbers.
    pub mach: [f64; 8],
    /// How many of `mach` are used.
    pub n_mach: u32,
    /// Altitudes (m).
    pub altitude: [f64; 8],
    /// How many of `altitude` are used (0: a table over Mach).
    pub n_altitude: u32,
    /// Numbers per point (1 or 3).
    pub width: u32,
    /// The values, altitude-major (the first `max(n_altitude, 1) * n_mach * width`).
    pub values: [f64; 96],
}

const _: () = assert!(MAX_TABLE_POINTS == 8 && MAX_GRID_NODES * MAX_GRID_WIDTH == 96);

/// The core grid of `g` (`None`: out of range).
fn core(g: &RpfcGrid) -> Option<Grid> {
    let (nm, nh, w) = (g.n_mach as usize, g.n_altitude as usize, g.width as usize);
    let n = nm.checked_mul(nh.max(1))?.checked_mul(w)?;
    let values = g.values.get(..n)?;
    Grid::new("grid", g.mach.get(..nm)?, g.altitude.get(..nh)?, values, w).ok()
}

/// The grid behind the pointer: `Ok(None)` for null (clear the key), `Err` for a grid
/// out of range.
///
/// # Safety
/// `grid` null or readable.
unsafe fn read(grid: *const RpfcGrid) -> Result<Option<Grid>, i32> {
    if grid.is_null() {
        return Ok(None);
    }
    // SAFETY: checked non-null; the caller guarantees it is readable.
    core(unsafe { &*grid }).map(Some).ok_or(RPFC_ERR_PARAM)
}

/// Sets one key of a controller's schedule (`Err`: the status code).
type SetKey<C> = fn(&mut C, u32, Option<Grid>) -> Result<(), i32>;

/// Set `key` of the controller in `ctrl` to `grid` with `set` (the `_set_grid`
/// functions).
///
/// # Safety
/// `ctrl` as for the controller's step function; `grid` null or readable.
unsafe fn set_grid<S: api::CApi>(ctrl: *mut S, key: u32, grid: *const RpfcGrid, set: SetKey<S::Controller>) -> i32 {
    if ctrl.is_null() {
        return RPFC_ERR_NULL;
    }
    match unsafe { read(grid) } {
        Ok(g) => unsafe { api::modify(ctrl, |c| set(c, key, g)) },
        Err(code) => code,
    }
}

/// PFC's (and PFC + NDO's) schedule with `key` set to `g`.
fn pfc(c: &mut Pfc, key: u32, g: Option<Grid>) -> Result<(), i32> {
    let mut s = *c.schedule_tables();
    match key {
        RPFC_KEY_PFC_RISE_TIME => s.rise_time = g,
        RPFC_KEY_NDO_GAINS if c.has_ndo() => s.ndo_gains = g,
        _ => return Err(RPFC_ERR_PARAM),
    }
    c.set_schedule(PfcSchedule { ..s }).map_err(|_| RPFC_ERR_PARAM)
}

fn sdre(c: &mut Sdre, key: u32, g: Option<Grid>) -> Result<(), i32> {
    let mut s = *c.schedule_tables();
    match key {
        RPFC_KEY_SDRE_Q => s.q = g,
        RPFC_KEY_SDRE_R => s.r = g,
        _ => return Err(RPFC_ERR_PARAM),
    }
    c.set_schedule(SdreSchedule { ..s }).map_err(|_| RPFC_ERR_PARAM)
}

fn iol_eso(c: &mut IolEso, key: u32, g: Option<Grid>) -> Result<(), i32> {
    let mut s = *c.schedule_tables();
    match key {
        RPFC_KEY_IOL_ESO_CONTROL_BANDWIDTH => s.control_bandwidth = g,
        RPFC_KEY_IOL_ESO_OBSERVER_BANDWIDTH => s.observer_bandwidth = g,
        RPFC_KEY_IOL_ESO_PREFILTER_BANDWIDTH => s.prefilter_bandwidth = g,
        _ => return Err(RPFC_ERR_PARAM),
    }
    c.set_schedule(IolEsoSchedule { ..s }).map_err(|_| RPFC_ERR_PARAM)
}

/// Schedule PFC's `key` (`RPFC_KEY_PFC_RISE_TIME`) over `grid` (null: fixed again): from
/// the next `rpfc_pfc_schedule` on (even at the condition last told), the parameter is
/// the grid's value at the told condition. Initialize the controller with the grid's
/// value at the design condition for a consistent start. Returns `RPFC_OK`,
/// `RPFC_ERR_NULL`, `RPFC_ERR_STATE`, or `RPFC_ERR_PARAM` (a key this controller does not
/// have, a grid out of range or of the wrong width: the controller unchanged).
///
/// # Safety
/// `ctrl` as for `rpfc_pfc_step`; `grid` null or readable.
#[no_mangle]
pub unsafe extern "C" fn rpfc_pfc_set_grid(ctrl: *mut RpfcPfc, key: u32, grid: *const RpfcGrid) -> i32 {
    unsafe { set_grid(ctrl, key, grid, pfc) }
}

/// [`rpfc_pfc_set_grid`] for PFC + NDO: keys `RPFC_KEY_PFC_RISE_TIME`,
/// `RPFC_KEY_NDO_GAINS` (3 numbers per point).
///
/// # Safety
/// `ctrl` as for `rpfc_pfc_ndo_step`; `grid` null or readable.
#[no_mangle]
pub unsafe extern "C" fn rpfc_pfc_ndo_set_grid(ctrl: *mut RpfcPfcNdo, key: u32, grid: *const RpfcGrid) -> i32 {
    unsafe { set_grid(ctrl, key, grid, pfc) }
}

/// [`rpfc_pfc_set_grid`] for SDRE: keys `RPFC_KEY_SDRE_Q` (3 numbers per point),
/// `RPFC_KEY_SDRE_R`.
///
/// # Safety
/// `ctrl` as for `rpfc_sdre_step`; `grid` null or readable.
#[no_mangle]
pub unsafe extern "C" fn rpfc_sdre_set_grid(ctrl: *mut RpfcSdre, key: u32, grid: *const RpfcGrid) -> i32 {
    unsafe { set_grid(ctrl, key, grid, sdre) }
}

/// [`rpfc_pfc_set_grid`] for IOL + ESO: keys `RPFC_KEY_IOL_ESO_CONTROL_BANDWIDTH`,
/// `RPFC_KEY_IOL_ESO_OBSERVER_BANDWIDTH`, `RPFC_KEY_IOL_ESO_PREFILTER_BANDWIDTH`.
///
/// # Safety
/// `ctrl` as for `rpfc_iol_eso_step`; `grid` null or readable.
#[no_mangle]
pub unsafe extern "C" fn rpfc_iol_eso_set_grid(ctrl: *mut RpfcIolEso, key: u32, grid: *const RpfcGrid) -> i32 {
    unsafe { set_grid(ctrl, key, grid, iol_eso) }
}
