//! Where the loop is broken, and the loop at each break point.
//!
//! The linearized loop has one input, the command `u` to the servo, and three
//! measurements `m = [alpha, q, delta]` to the controller: the plant with its hardware
//! `h(k+1) = A_h h + B_h u`, `m = C_h h` ([`super::sampled`]), and the controller
//! `s(k+1) = F_s s + F_x m̃`, `u = G_s s + G_x m̃` of the measurements `m̃` it receives.
//! In the frequency domain `P(z) = C_h (zI - A_h)^-1 B_h` (3 x 1) and
//! `K(z) = G_s (zI - F_s)^-1 F_x + G_x` (1 x 3). Every loop is negative feedback: the
//! closed loop is `feedback(L, 1)`.
//!
//! * `plant-input`: `L = -K P` (input the plant input, output minus the command).
//! * `alpha-sensor`, `q-sensor`, `delta-sensor` (channel `c`): the controller receives
//!   `v_c` instead of `m_c`, all other channels closed; `L_c = -K_c P_c / (1 - Σ_{j≠c}
//!   K_j P_j)` (input `v_c`, output `-m_c`).
//! * `sensors`: all three channels broken at once, the 3 x 3 loop `L_o = -P K` at the
//!   measurements ([`super::multiloop`] for its disk margin).
//!
//! The state-space realizations (for the poles, `loop.json` and python-control) are
//! assembled from the parts; the responses of the sensor breaks are evaluated from `P`
//! and `K` ([`Factors`]: two small Hessenberg solves per frequency serve every break),
//! with the realization as the fallback where a part has a pole on the unit circle (the
//! controller's integrator at `ω = 0`) that the loop does not.

use std::cell::OnceCell;

use nalgebra::{DMatrix, DVector, RowDVector};

use super::linearize::{ControllerJacobian, LoopState};
use super::sampled::Sampled;
use super::statespace::{real_at_ends, unit_points, Eval, Evaluator, Evaluator3, StateSpace, C64};

/// `(P, K)` at one point; `None` at a pole of either.
pub type FactorValue = Option<([C64; 3], [C64; 3])>;

/// Where the loop is broken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum BreakPoint {
    /// The command from the controller to the servo (today's, the default).
    #[default]
    PlantInput,
    /// One measurement channel (0: alpha, 1: q, 2: delta), the others closed.
    Sensor(usize),
    /// All measurement channels at once (multi-loop), and each alone.
    Sensors,
}

impl BreakPoint {
    /// Every break point, in order.
    pub const ALL: [BreakPoint; 5] =
        [Self::PlantInput, Self::Sensor(0), Self::Sensor(1), Self::Sensor(2), Self::Sensors];

    /// The name (`--loop`, `margins.json` `loop`, `margins.csv` `loop`).
    pub fn name(self) -> &'static str {
        match self {
            Self::PlantInput => "plant-input",
            Self::Sensor(0) => "alpha-sensor",
            Self::Sensor(1) => "q-sensor",
            Self::Sensor(_) => "delta-sensor",
            Self::Sensors => "sensors",
        }
    }

    /// Words for titles: "the plant input", "the alpha measurement", ...
    pub fn describe(self) -> &'static str {
        match self {
            Self::PlantInput => "the plant input",
            Self::Sensor(0) => "the alpha measurement",
            Self::Sensor(1) => "the q measurement",
            Self::Sensor(_) => "the delta measurement",
            Self::Sensors => "all measurements at once",
        }
    }

    /// The valid names, comma separated.
    pub fn valid_names() -> String {
        Self::ALL.iter().map(|b| b.name()).collect::<Vec<_>>().join(", ")
    }

    /// The SISO breaks of the multi-loop break (each measurement alone).
    pub const SENSORS: [BreakPoint; 3] = [Self::Sensor(0), Self::Sensor(1), Self::Sensor(2)];
}

impl std::fmt::Display for BreakPoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BreakPoint {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|b| b.name() == s).ok_or_else(|| {
            format!(
                "loop = {}: expected one of {}",
                crate::text::escape_controls(&s.chars().take(60).collect::<String>()),
                Self::valid_names()
            )
        })
    }
}

/// The linearized loop in parts: the plant with its hardware and the controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Assembled {
    /// The plant with its hardware.
    pub hw: Sampled,
    /// The controller.
    pub ctrl: ControllerJacobian,
    /// Sample time (s).
    pub dt: f64,
}

impl Assembled {
    /// The hardware's order.
    pub fn nh(&self) -> usize {
        self.hw.a.nrows()
    }

    /// The loop's order (hardware + controller).
    pub fn order(&self) -> usize {
        self.nh() + self.ctrl.fs.nrows()
    }

    /// The states, in order.
    pub fn states(&self, controller_names: &[LoopState]) -> Vec<LoopState> {
        let mut v: Vec<LoopState> =
            self.hw.names.iter().map(|(n, u)| LoopState { name: n.clone(), unit: u.clone() }).collect();
        v.extend(controller_names.iter().cloned());
        v
    }

    /// The closed loop's state matrix (the same at every break point).
    pub fn closed_loop(&self) -> DMatrix<f64> {
        closed_loop(&self.hw, &self.ctrl)
    }

    /// The loop broken at `at` (a SISO break: the plant input or one channel).
    pub fn siso(&self, at: BreakPoint) -> StateSpace {
        let (nh, ns) = (self.nh(), self.ctrl.fs.nrows());
        let n = nh + ns;
        let (hw, c) = (&self.hw, &self.ctrl);
        let ch = match at {
            BreakPoint::Sensor(ch) => Some(ch),
            _ => None,
        };
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        let mut out = RowDVector::zeros(n);
        a.view_mut((0, 0), (nh, nh)).copy_from(&hw.a);
        a.view_mut((nh, nh), (ns, ns)).copy_from(&c.fs);
        for j in 0..3 {
            if Some(j) == ch {
                continue;
            }
            let m = hw.meas[j];
            for r in 0..ns {
                a[(nh + r, m)] += c.fx[(r, j)];
            }
            if ch.is_some() {
                // the other channels close through the controller's feedthrough
                for r in 0..nh {
                    a[(r, m)] += hw.b[r] * c.gx[j];
                }
            }
        }
        match ch {
            None => {
                for r in 0..nh {
                    b[r] = hw.b[r];
                }
                for j in 0..3 {
                    out[hw.meas[j]] -= c.gx[j];
                }
                for r in 0..ns {
                    out[nh + r] = -c.gs[r];
                }
            }
            Some(ch) => {
                for r in 0..nh {
                    for k in 0..ns {
                        a[(r, nh + k)] += hw.b[r] * c.gs[k];
                    }
                    b[r] = hw.b[r] * c.gx[ch];
                }
                for r in 0..ns {
                    b[nh + r] = c.fx[(r, ch)];
                }
                out[hw.meas[ch]] = -1.0;
            }
        }
        StateSpace::new(a, b, out, 0.0, self.dt).expect("sizes by construction")
    }

    /// The 3 x 3 loop broken at every measurement at once: `(a, b (n x 3), c (3 x n))`, `d = 0`
    /// (input the measurements the controller receives, output minus the measurements).
    pub fn sensors_mimo(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (nh, ns) = (self.nh(), self.ctrl.fs.nrows());
        let n = nh + ns;
        let (hw, c) = (&self.hw, &self.ctrl);
        let mut a = DMatrix::zeros(n, n);
        a.view_mut((0, 0), (nh, nh)).copy_from(&hw.a);
        a.view_mut((nh, nh), (ns, ns)).copy_from(&c.fs);
        for r in 0..nh {
            for k in 0..ns {
                a[(r, nh + k)] = hw.b[r] * c.gs[k];
            }
        }
        let mut b = DMatrix::zeros(n, 3);
        let mut out = DMatrix::zeros(3, n);
        for j in 0..3 {
            for r in 0..nh {
                b[(r, j)] = hw.b[r] * c.gx[j];
            }
            for r in 0..ns {
                b[(nh + r, j)] = c.fx[(r, j)];
            }
            out[(j, hw.meas[j])] = -1.0;
        }
        (a, b, out)
    }

    /// The closed loop's input matrix for a noise added to channel `c`'s measurement.
    pub fn noise_input(&self, c: usize) -> DVector<f64> {
        self.siso(BreakPoint::Sensor(c)).b
    }

    /// The command `u = C_u z + G_x n` of the closed loop's state `z` and the noise `n`
    /// on the measurements: `(C_u, G_x)`.
    pub fn command(&self) -> (RowDVector<f64>, [f64; 3]) {
        let (nh, ns) = (self.nh(), self.ctrl.fs.nrows());
        let mut cu = RowDVector::zeros(nh + ns);
        for j in 0..3 {
            cu[self.hw.meas[j]] += self.ctrl.gx[j];
        }
        for r in 0..ns {
            cu[nh + r] = self.ctrl.gs[r];
        }
        (cu, [0, 1, 2].map(|j| self.ctrl.gx[j]))
    }

    /// `P` and `K` ([`Factors`]).
    pub fn factors(&self) -> Factors {
        let nh = self.nh();
        let c = &self.ctrl;
        let sel = |j: usize| DVector::from_fn(nh, |i, _| if i == self.hw.meas[j] { 1.0 } else { 0.0 });
        let p = Evaluator3::new(&self.hw.a, &self.hw.b, [sel(0), sel(1), sel(2)], [0.0; 3]);
        let fst = c.fs.transpose();
        let gst = c.gs.transpose();
        let col = |j: usize| c.fx.column(j).into_owned();
        let k = Evaluator3::new(&fst, &gst, [col(0), col(1), col(2)], [c.gx[0], c.gx[1], c.gx[2]]);
        Factors { p, k, dt: self.dt }
    }
}

/// The closed loop's state matrix of the hardware `hw` and the controller `c`.
pub fn closed_loop(hw: &Sampled, c: &ControllerJacobian) -> DMatrix<f64> {
    let (nh, ns) = (hw.a.nrows(), c.fs.nrows());
    let mut a = DMatrix::zeros(nh + ns, nh + ns);
    a.view_mut((0, 0), (nh, nh)).copy_from(&hw.a);
    a.view_mut((nh, nh), (ns, ns)).copy_from(&c.fs);
    for j in 0..3 {
        let m = hw.meas[j];
        for r in 0..nh {
            a[(r, m)] += hw.b[r] * c.gx[j];
        }
        for r in 0..ns {
            a[(nh + r, m)] += c.fx[(r, j)];
        }
    }
    for r in 0..nh {
        for k in 0..ns {
            a[(r, nh + k)] += hw.b[r] * c.gs[k];
        }
    }
    a
}

/// `P(z)` (3 x 1, the measurements' response to the command) and `K(z)` (1 x 3).
#[derive(Debug, Clone)]
pub struct Factors {
    p: Evaluator3,
    k: Evaluator3,
    dt: f64,
}

impl Factors {
    /// `(P, K)` at `z`; `None` at a pole of either.
    pub fn at_z(&self, z: C64, work: &mut Vec<C64>) -> Option<([C64; 3], [C64; 3])> {
        Some((self.p.at_z(z, work)?, self.k.at_z(z, work)?))
    }

    /// [`Factors::at_z`] at each of `zs` (bit for bit; the points batched).
    pub fn at_each_z(&self, zs: &[C64]) -> Vec<FactorValue> {
        let (mut p, mut k) = (Vec::with_capacity(zs.len()), Vec::with_capacity(zs.len()));
        self.p.at_each_z(zs, &mut p);
        self.k.at_each_z(zs, &mut k);
        p.into_iter().zip(k).map(|(p, k)| Some((p?, k?))).collect()
    }

    /// The sample time (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

/// `L_c` of the loop broken at channel `c` from `P`, `K`.
pub fn sensor_loop(p: &[C64; 3], k: &[C64; 3], c: usize) -> C64 {
    let one = C64::new(1.0, 0.0);
    let mut rest = one;
    for j in 0..3 {
        if j != c {
            rest -= k[j] * p[j];
        }
    }
    -(k[c] * p[c]) / rest
}

/// The response of a SISO break from its [`Factors`], the realization's [`Evaluator`]
/// where the factors cannot be evaluated.
#[derive(Debug, Clone)]
pub struct BreakEval {
    factors: Factors,
    channel: usize,
    /// The realization, reduced to Hessenberg form only when first needed (rarely: where
    /// the factors cannot be evaluated).
    ss: StateSpace,
    fallback: OnceCell<Evaluator>,
}

impl BreakEval {
    /// The loop broken at `channel`, realized as `ss`.
    pub fn new(factors: Factors, channel: usize, ss: &StateSpace) -> Self {
        Self { factors, channel, ss: ss.clone(), fallback: OnceCell::new() }
    }

    fn fallback(&self) -> &Evaluator {
        self.fallback.get_or_init(|| self.ss.response())
    }
}

impl BreakEval {
    /// `L_c(z)` from the factors' value `pk` at `z`.
    fn at_factors(&self, z: C64, pk: FactorValue, work: &mut Vec<C64>) -> Option<C64> {
        match pk {
            Some((p, k)) => {
                let l = sensor_loop(&p, &k, self.channel);
                if l.re.is_finite() && l.im.is_finite() {
                    Some(l)
                } else {
                    self.fallback().at_z(z, work)
                }
            }
            None => self.fallback().at_z(z, work),
        }
    }

    /// [`Eval::at`] at the points `zs` ([`unit_points`] of a grid) from the factors' values
    /// there, `pk` (one evaluation of the factors serves every channel).
    pub fn at_each_from(&self, zs: &[C64], pk: &[FactorValue]) -> Vec<Option<C64>> {
        let mut work = Vec::new();
        let mut out: Vec<Option<C64>> = zs.iter().zip(pk).map(|(&z, &v)| self.at_factors(z, v, &mut work)).collect();
        real_at_ends(zs, &mut out);
        out
    }
}

impl Eval for BreakEval {
    fn dt(&self) -> f64 {
        self.factors.dt
    }
    fn at_z(&self, z: C64, work: &mut Vec<C64>) -> Option<C64> {
        let pk = self.factors.at_z(z, work);
        self.at_factors(z, pk, work)
    }
    fn at_each(&self, omega: &[f64], out: &mut Vec<Option<C64>>) {
        let zs = unit_points(omega, self.factors.dt);
        *out = self.at_each_from(&zs, &self.factors.at_each_z(&zs));
    }
}

#[cfg(test)]
mod tests {
    use super::super::statespace::unit_point;
    use super::super::trim::{settle, TrimSettings};
    use super::*;
    use crate::controllers::ControllerKind;
    use crate::scenario::Scenario;

    fn assembled(name: &str, kind: ControllerKind, alpha: f64) -> Assembled {
        let sc = Scenario::load(name).unwrap();
        let plant = sc.plant();
        let op = settle(&sc, &plant, kind, alpha, &TrimSettings::default()).unwrap();
        let hw = super::super::hardware::LinearHardware::of(&sc, &plant).unwrap();
        super::super::linearize::assemble(&sc, &plant, &op, &hw).unwrap()
    }

    /// Every break's realization has the closed loop's poles, and its response equals
    /// the factored form; the plant-input break is today's loop.
    #[test]
    fn breaks_share_the_closed_loop_and_match_the_factors() {
        for kind in ControllerKind::ALL {
            let asm = assembled("fig2", kind, 5.0);
            let cl = super::super::statespace::eigenvalues(&asm.closed_loop()).unwrap();
            let f = asm.factors();
            let mut work = Vec::new();
            for at in [BreakPoint::PlantInput, BreakPoint::Sensor(0), BreakPoint::Sensor(1), BreakPoint::Sensor(2)] {
                let ss = asm.siso(at);
                let mine = super::super::statespace::eigenvalues(&ss.closed_loop_a().unwrap()).unwrap();
                for (p, q) in mine.iter().zip(&cl) {
                    assert!((p - q).norm() < 1e-6, "{kind} {at}: {p} vs {q}");
                }
                let ev = ss.response();
                for w in [0.3, 7.0, 55.0, 200.0] {
                    let z = unit_point(w, asm.dt);
                    let want = ev.at_z(z, &mut work).unwrap();
                    let (p, k) = f.at_z(z, &mut work).unwrap();
                    let got = match at {
                        BreakPoint::Sensor(c) => sensor_loop(&p, &k, c),
                        _ => -(k[0] * p[0] + k[1] * p[1] + k[2] * p[2]),
                    };
                    assert!((got - want).norm() < 1e-9 * (1.0 + want.norm()), "{kind} {at} {w}: {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn names_round_trip() {
        for b in BreakPoint::ALL {
            assert_eq!(b.name().parse::<BreakPoint>().unwrap(), b);
        }
        let e = "plant".parse::<BreakPoint>().unwrap_err();
        assert!(e.starts_with("loop = plant: expected one of plant-input, alpha-sensor"), "{e}");
    }
}
