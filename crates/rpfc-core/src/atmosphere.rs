//! The ICAO standard atmosphere (Doc 7488, 1993; identical to the U.S. Standard
//! Atmosphere 1976 below 32 km): temperature, pressure, density and speed of sound at a
//! geometric altitude, from -2 km to 32 km.
//!
//! The standard is written in geopotential height `H = r0 h / (r0 + h)` (`r0` = 6 356 766
//! m, `h` the geometric altitude above mean sea level). In each layer the temperature is
//! linear in `H`, `T = T_b + L (H - H_b)`, and hydrostatic balance with `g0` gives
//!
//! ```text
//! L != 0:  p = p_b (T_b / T)^(g0 M / (R* L))
//! L == 0:  p = p_b exp(-g0 M (H - H_b) / (R* T_b))
//! rho = p M / (R* T),   a = sqrt(gamma R* T / M)
//! ```
//!
//! with the layers (base `H_b` m, `T_b` K, lapse `L` K/m) 0: 288.15, -0.0065;
//! 11 000: 216.65, 0; 20 000: 216.65, +0.001; 32 000 (the top of the range). The base
//! pressures follow from `p0` = 101 325 Pa. Constants of the 1976 standard: `g0` =
//! 9.806 65 m/s², `R*` = 8.314 32 J/(mol K), `M` = 0.028 964 4 kg/mol, `gamma` = 1.4.
//! Below sea level the first layer is extended (to -2 km, as the ICAO tables are).

use crate::math;

/// Lowest geometric altitude served (m).
pub const MIN_ALTITUDE: f64 = -2_000.0;
/// Highest geometric altitude served (m): the top of the third layer (geopotential
/// 32 km is geometric 32 162 m).
pub const MAX_ALTITUDE: f64 = 32_161.0;

/// Effective earth radius of the geopotential conversion (m).
pub const EARTH_RADIUS: f64 = 6_356_766.0;
/// Standard gravity (m/s²).
pub const G0: f64 = 9.806_65;
/// Universal gas constant of the 1976 standard (J/(mol K)).
pub const R_STAR: f64 = 8.314_32;
/// Molar mass of air (kg/mol).
pub const MOLAR_MASS: f64 = 0.028_964_4;
/// Ratio of specific heats.
pub const GAMMA: f64 = 1.4;
/// Sea-level pressure (Pa).
pub const P0: f64 = 101_325.0;
/// Sea-level temperature (K).
pub const T0: f64 = 288.15;

/// Layers: (base geopotential height m, base temperature K, lapse rate K/m).
const LAYERS: [(f64, f64, f64); 3] = [(0.0, 288.15, -0.0065), (11_000.0, 216.65, 0.0), (20_000.0, 216.65, 0.001)];

/// The state of the standard atmosphere at one altitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirState {
    /// Geometric altitude (m).
    pub altitude: f64,
    /// Geopotential height (m).
    pub geopotential: f64,
    /// Temperature (K).
    pub temperature: f64,
    /// Pressure (Pa).
    pub pressure: f64,
    /// Density (kg/m³).
    pub density: f64,
    /// Speed of sound (m/s).
    pub speed_of_sound: f64,
}

/// Geopotential height (m) of a geometric altitude (m).
pub fn geopotential(altitude: f64) -> f64 {
    EARTH_RADIUS * altitude / (EARTH_RADIUS + altitude)
}

fn pressure_in_layer(p_b: f64, t_b: f64, lapse: f64, dh: f64) -> f64 {
    let k = G0 * MOLAR_MASS / R_STAR;
    if lapse == 0.0 {
        p_b * math::exp(-k * dh / t_b)
    } else {
        p_b * math::pow(t_b / (t_b + lapse * dh), k / lapse)
    }
}

/// The standard atmosphere at geometric altitude `altitude` (m); `None` outside
/// [`MIN_ALTITUDE`, `MAX_ALTITUDE`] or for a non-finite altitude.
///
/// ```
/// use rpfc_core::atmosphere::standard;
/// let sea = standard(0.0).unwrap();
/// assert!((sea.density - 1.225).abs() < 1e-4 && (sea.speed_of_sound - 340.294).abs() < 1e-3);
/// assert!(standard(40_000.0).is_none());
/// ```
pub fn standard(altitude: f64) -> Option<AirState> {
    if !(altitude.is_finite() && (MIN_ALTITUDE..=MAX_ALTITUDE).contains(&altitude)) {
        return None;
    }
    let h = geopotential(altitude);
    let mut p_b = P0;
    let mut layer = LAYERS[0];
    for (i, &(h_b, t_b, lapse)) in LAYERS.iter().enumerate() {
        let top = LAYERS.get(i + 1).map_or(f64::INFINITY, |l| l.0);
        layer = (h_b, t_b, lapse);
        if h < top {
            break;
        }
        // the base pressure of the next layer
        p_b = pressure_in_layer(p_b, t_b, lapse, top - h_b);
    }
    let (h_b, t_b, lapse) = layer;
    let temperature = t_b + lapse * (h - h_b);
    let pressure = pressure_in_layer(p_b, t_b, lapse, h - h_b);
    let density = pressure * MOLAR_MASS / (R_STAR * temperature);
    let speed_of_sound = math::sqrt(GAMMA * R_STAR * temperature / MOLAR_MASS);
    Some(AirState { altitude, geopotential: h, temperature, pressure, density, speed_of_sound })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), Table I, geometric altitudes:
    /// (h m, T K, p Pa, rho kg/m³, a m/s).
    const TABLE: [(f64, f64, f64, f64, f64); 9] = [
        (-1_000.0, 294.651, 1.13929e5, 1.3470, 344.111),
        (0.0, 288.150, 1.01325e5, 1.2250, 340.294),
        (1_000.0, 281.651, 8.98746e4, 1.1117, 336.435),
        (2_000.0, 275.154, 7.95014e4, 1.0066, 332.532),
        (5_000.0, 255.676, 5.40482e4, 0.73643, 320.545),
        (10_000.0, 223.252, 2.64999e4, 0.41351, 299.532),
        (15_000.0, 216.650, 1.21118e4, 0.19476, 295.069),
        (20_000.0, 216.650, 5.52929e3, 0.088910, 295.069),
        (30_000.0, 226.509, 1.19703e3, 0.018410, 301.709),
    ];

    #[test]
    fn matches_the_published_table() {
        for (h, t, p, rho, a) in TABLE {
            let s = standard(h).unwrap();
            // the table's values are given to 6 significant digits (rho to 5)
            assert!((s.temperature - t).abs() < 2e-3, "T at {h}: {}", s.temperature);
            assert!((s.pressure / p - 1.0).abs() < 2e-5, "p at {h}: {}", s.pressure);
            assert!((s.density / rho - 1.0).abs() < 1e-4, "rho at {h}: {}", s.density);
            assert!((s.speed_of_sound - a).abs() < 2e-3, "a at {h}: {}", s.speed_of_sound);
        }
    }

    #[test]
    fn layers_join_continuously_and_the_range_is_enforced() {
        for h_geo in [11_019.065, 20_063.1] {
            let (lo, hi) = (standard(h_geo - 1e-6).unwrap(), standard(h_geo + 1e-6).unwrap());
            assert!((lo.pressure - hi.pressure).abs() < 1e-3 && (lo.temperature - hi.temperature).abs() < 1e-6);
        }
        assert!((geopotential(11_019.065) - 11_000.0).abs() < 0.01);
        for bad in [f64::NAN, f64::INFINITY, -2_001.0, 32_200.0] {
            assert!(standard(bad).is_none(), "{bad}");
        }
        // the paper's flight condition: 6096 m (20 000 ft): 0.6531 kg/m³ (Table 1 rounds
        // it to 0.654), and Mach 3 there is 3 x 316.0 = 948.1 m/s (Table 1: 947.6)
        let s = standard(6096.0).unwrap();
        assert!((s.density - 0.6531).abs() < 1e-4, "{}", s.density);
        assert!((3.0 * s.speed_of_sound - 948.1).abs() < 0.1, "{}", s.speed_of_sound);
    }
}
