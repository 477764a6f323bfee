//! Dryden turbulence that follows altitude: the vertical intensity `sigma_w` and scale
//! length `L_w` of MIL-F-8785C (section 3.7.2; the same model in MIL-HDBK-1797) for a
//! named severity, `[gust] kind = "dryden"`, `intensity = "light" | "moderate" | "severe"`.
//!
//! * Low altitude, `h <= 1000 ft`: `L_w = h` and `sigma_w = 0.1 W20`, the wind speed at
//!   20 ft being 15 kt (light), 30 kt (moderate) or 45 kt (severe). Below 10 ft the
//!   model is taken at 10 ft (it has no length at the ground: rpfc's decision).
//! * Medium and high altitude, `h >= 2000 ft`: `L_w = 1750 ft` (533.4 m) and `sigma_w`
//!   from the standard's figure of the intensity against altitude for a probability of
//!   exceedance: 1e-2 (light), 1e-3 (moderate), 1e-5 (severe), linear between the
//!   tabulated altitudes (500 ft to 80 000 ft; the end values beyond them).
//! * Between 1000 and 2000 ft, `sigma_w` and `L_w` are linear in altitude between the two.
//!
//! The altitude is the flight condition's at `t = 0` (`[flight]`), or `[gust] altitude`.

use serde::{Deserialize, Serialize};

/// A turbulence severity (MIL-F-8785C).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Intensity {
    /// Probability of exceedance 1e-2 above 2000 ft; W20 = 15 kt below 1000 ft.
    Light,
    /// Probability of exceedance 1e-3; W20 = 30 kt.
    Moderate,
    /// Probability of exceedance 1e-5; W20 = 45 kt.
    Severe,
}

const FT: f64 = 0.3048;
const KT: f64 = 1852.0 / 3600.0;

/// The altitudes (ft) of the high-altitude intensity table.
const TABLE_FT: [f64; 12] =
    [500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0, 80000.0];

/// `sigma_w` (ft/s) at [`TABLE_FT`] for the probabilities of exceedance 1e-2, 1e-3, 1e-5
/// (MIL-F-8785C, figure 7, as tabulated in flight simulators).
const SIGMA_FT_S: [[f64; 12]; 3] = [
    [6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0],
    [8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0],
    [15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1],
];

impl Intensity {
    fn row(self) -> usize {
        match self {
            Self::Light => 0,
            Self::Moderate => 1,
            Self::Severe => 2,
        }
    }

    /// The wind speed at 20 ft (kt) of the low-altitude model.
    fn w20_kt(self) -> f64 {
        match self {
            Self::Light => 15.0,
            Self::Moderate => 30.0,
            Self::Severe => 45.0,
        }
    }

    /// `(sigma_w, L_w)` (m/s, m) at geometric altitude `altitude` (m).
    pub fn dryden(self, altitude: f64) -> (f64, f64) {
        let h = (altitude / FT).max(10.0);
        let low = |h: f64| (0.1 * self.w20_kt() * KT, h * FT);
        let high = |h: f64| (self.high_sigma_ft_s(h) * FT, 1750.0 * FT);
        if h <= 1000.0 {
            low(h)
        } else if h >= 2000.0 {
            high(h)
        } else {
            let ((s0, l0), (s1, l1)) = (low(1000.0), high(2000.0));
            let f = (h - 1000.0) / 1000.0;
            (s0 + f * (s1 - s0), l0 + f * (l1 - l0))
        }
    }

    fn high_sigma_ft_s(self, h: f64) -> f64 {
        let row = &SIGMA_FT_S[self.row()];
        if h <= TABLE_FT[0] {
            return row[0];
        }
        for i in 1..TABLE_FT.len() {
            if h <= TABLE_FT[i] {
                let f = (h - TABLE_FT[i - 1]) / (TABLE_FT[i] - TABLE_FT[i - 1]);
                return row[i - 1] + f * (row[i] - row[i - 1]);
            }
        }
        row[TABLE_FT.len() - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_standards_values() {
        // low altitude: sigma_w = 0.1 W20, L_w = h
        let (s, l) = Intensity::Moderate.dryden(500.0 * FT);
        assert!((s - 3.0 * KT).abs() < 1e-12 && (l - 500.0 * FT).abs() < 1e-9, "{s} {l}");
        // at a tabulated altitude: the table's value, L = 1750 ft
        let (s, l) = Intensity::Severe.dryden(15000.0 * FT);
        assert!((s - 22.1 * FT).abs() < 1e-12 && (l - 533.4).abs() < 1e-9, "{s} {l}");
        // between two tabulated altitudes: linear (light, 5625 ft: halfway 3750 - 7500)
        let (s, _) = Intensity::Light.dryden(5625.0 * FT);
        assert!((s - 7.05 * FT).abs() < 1e-12, "{s}");
        // the transition 1000 - 2000 ft is continuous at both ends
        for h in [1000.0, 2000.0] {
            let a = Intensity::Light.dryden((h - 1e-6) * FT);
            let b = Intensity::Light.dryden((h + 1e-6) * FT);
            assert!((a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6, "{h}: {a:?} {b:?}");
        }
        // the ground and beyond the table: held
        assert_eq!(Intensity::Light.dryden(-100.0), Intensity::Light.dryden(10.0 * FT));
        assert_eq!(Intensity::Severe.dryden(30000.0).0, 5.1 * FT);
        // severity orders the intensity at every altitude
        for k in 0..200 {
            let h = k as f64 * 150.0;
            let (l, m, s) =
                (Intensity::Light.dryden(h).0, Intensity::Moderate.dryden(h).0, Intensity::Severe.dryden(h).0);
            assert!(l <= m && m <= s, "{h}: {l} {m} {s}");
        }
    }
}
