//! The sampled-data model of the plant with its hardware: one control period `Ts` of the
//! continuous linearization `x_c' = A_c x_c + B_c w`, with any input and sensor delays,
//! as a discrete state space `h(k+1) = A h(k) + B u(k)`, the measurement of channel `c`
//! the state `h[meas[c]]`.
//!
//! # Delays (the contract of the nonlinear loop)
//! * **Input delay** `τ = m Ts + θ` (`0 <= θ < Ts`): the plant's input at `t` is
//!   `input_gain u(j)` for the latest control instant `t_j <= t - τ`. Over period `k` it
//!   is `u(k-m-1)` on `[t_k, t_k + θ)` and `u(k-m)` on `[t_k + θ, t_{k+1})`: the period
//!   is split at `θ`, and the commands `u(k-1) .. u(k-m-[θ>0])` are states.
//! * **Sensor delay** `τ_c = m_c Ts + θ_c`: the controller receives at `t_k` the chain's
//!   output at `t_k - τ_c`. With `θ_c = 0`, the samples `y_c(k-1) .. y_c(k-m_c)` are
//!   states; otherwise the sample `s_c(j) = y_c(t_j - θ_c)` is taken inside the period
//!   before `t_j` (the period is also split at `Ts - θ_c`) and `s_c(k) .. s_c(k-m_c)` are
//!   states.
//!
//! Each piece of a split period is the exact discretization of the continuous model over
//! its length `δ`: `(Φ_δ, Γ_δ)` from the matrix exponential of `[[A_c, B_c], [0, 0]] δ`.
//! A whole period without a split uses the given full-period map (the RK4 Jacobian of
//! [`super::linearize::plant_jacobian`] for the paper's loop, so that its model is
//! exactly today's), else the exponential.
//!
//! State order: `[x_c; the input line (u(k-1), u(k-2), ...); per channel, its samples
//! (newest first)]`.

use nalgebra::{DMatrix, DVector};

/// Delays (s): of the plant input, and of each measurement channel `[alpha, q, delta]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Delays {
    /// The plant input's delay (s).
    pub input: f64,
    /// The measurements' delays (s).
    pub sensors: [f64; 3],
}

/// `τ = m Ts + θ`, `0 <= θ < Ts`; a `θ` within 1e-9 `Ts` of 0 or `Ts` is rounded to a whole
/// number of periods.
pub fn split(tau: f64, ts: f64) -> (usize, f64) {
    let tau = tau.max(0.0);
    let periods = tau / ts;
    let m = periods.floor();
    let frac = periods - m;
    if frac < 1e-9 {
        (m as usize, 0.0)
    } else if frac > 1.0 - 1e-9 {
        (m as usize + 1, 0.0)
    } else {
        (m as usize, tau - m * ts)
    }
}

/// The exact discretization over a length `δ` of `x' = A x + B w` with `w` held.
pub fn discretize(a: &DMatrix<f64>, b: &DVector<f64>, delta: f64) -> (DMatrix<f64>, DVector<f64>) {
    let n = a.nrows();
    let mut m = DMatrix::zeros(n + 1, n + 1);
    for i in 0..n {
        for j in 0..n {
            m[(i, j)] = a[(i, j)] * delta;
        }
        m[(i, n)] = b[i] * delta;
    }
    let e = m.exp();
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, 1)).column(0).into_owned())
}

/// The exact discretizations of the pieces of a period already computed, by their length
/// (at most [`Pieces::KEPT`], the oldest dropped first): a search that samples the same
/// model at many delays recomputes only the pieces whose length changed (the same length
/// gives the same bits).
#[derive(Debug, Clone, Default)]
pub struct Pieces(Vec<(f64, DMatrix<f64>, DVector<f64>)>);

impl Pieces {
    /// How many pieces are kept.
    pub const KEPT: usize = 4;

    /// [`discretize`] of `a`, `b` over `delta`, from the kept pieces when it is one.
    fn discretize(&mut self, a: &DMatrix<f64>, b: &DVector<f64>, delta: f64) -> (DMatrix<f64>, DVector<f64>) {
        if let Some((_, phi, gamma)) = self.0.iter().find(|p| p.0.to_bits() == delta.to_bits()) {
            return (phi.clone(), gamma.clone());
        }
        let (phi, gamma) = discretize(a, b, delta);
        if self.0.len() == Self::KEPT {
            self.0.remove(0);
        }
        self.0.push((delta, phi.clone(), gamma.clone()));
        (phi, gamma)
    }
}

/// The continuous model and where the measurements read it.
#[derive(Debug, Clone)]
pub struct Continuous {
    /// `A_c` (n_c x n_c).
    pub a: DMatrix<f64>,
    /// `B_c` (n_c).
    pub b: DVector<f64>,
    /// The state each channel's sensor chain outputs (a filter's output or the plant state).
    pub taps: [usize; 3],
    /// Names and units of the continuous states.
    pub names: Vec<(String, String)>,
    /// The full-period map to use when a period is not split (`None`: the exponential).
    pub full: Option<(DMatrix<f64>, DVector<f64>)>,
}

/// The discrete model of the plant with its hardware.
#[derive(Debug, Clone, PartialEq)]
pub struct Sampled {
    /// `A` (n x n).
    pub a: DMatrix<f64>,
    /// `B` (n).
    pub b: DVector<f64>,
    /// The state each channel's measurement (what the controller receives) is.
    pub meas: [usize; 3],
    /// Names and units of the states.
    pub names: Vec<(String, String)>,
}

/// A linear function of the period's start: `x_c(t) = mx x_c(k) + old w_old + new w_new`.
#[derive(Debug, Clone)]
struct Map {
    mx: DMatrix<f64>,
    old: DVector<f64>,
    new: DVector<f64>,
}

/// One row of a period's map: the coefficients on `x_c(k)`, on `w_old`, on `w_new`.
type Row = (Vec<f64>, f64, f64);

/// The timing of one configuration of delays.
#[derive(Debug, Clone, Copy)]
struct Timing {
    ts: f64,
    m_u: usize,
    theta_u: f64,
    sensors: [(usize, f64); 3],
}

impl Timing {
    fn new(ts: f64, d: &Delays) -> Self {
        let (m_u, theta_u) = split(d.input, ts);
        Self { ts, m_u, theta_u, sensors: d.sensors.map(|t| split(t, ts)) }
    }

    /// Length of the input line: `u(k-1) .. u(k-L)`.
    fn input_line(&self) -> usize {
        self.m_u + usize::from(self.theta_u > 0.0)
    }

    /// Length of channel `c`'s line.
    fn sensor_line(&self, c: usize) -> usize {
        let (m, th) = self.sensors[c];
        m + usize::from(th > 0.0)
    }
}

impl Continuous {
    /// The map over `[0, until]` of the period (input switching at `θ_u`), calling `at`
    /// at each sampling instant `Ts - θ_c` in it, with the map there.
    fn propagate(&self, tm: &Timing, until: f64, pieces: &mut Pieces, mut at: impl FnMut(usize, &Map)) -> Map {
        let n = self.a.nrows();
        let mut events: Vec<(f64, Option<usize>)> = Vec::new();
        if tm.theta_u > 0.0 {
            events.push((tm.theta_u, None));
        }
        for c in 0..3 {
            let th = tm.sensors[c].1;
            if th > 0.0 {
                events.push((tm.ts - th, Some(c)));
            }
        }
        events.retain(|e| e.0 <= until);
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        if events.is_empty()
            && until >= tm.ts
            && let Some((phi, gamma)) = &self.full
        {
            return Map { mx: phi.clone(), old: DVector::zeros(n), new: gamma.clone() };
        }
        let mut map = Map { mx: DMatrix::identity(n, n), old: DVector::zeros(n), new: DVector::zeros(n) };
        let mut t = 0.0;
        let ends: Vec<(f64, Option<usize>)> = events.into_iter().chain([(until, None)]).collect();
        for (tb, event) in ends {
            let delta = tb - t;
            if delta > 1e-15 * tm.ts {
                let (phi, gamma) = pieces.discretize(&self.a, &self.b, delta);
                map.mx = &phi * &map.mx;
                map.old = &phi * &map.old;
                map.new = &phi * &map.new;
                if t < tm.theta_u {
                    map.old += &gamma;
                } else {
                    map.new += &gamma;
                }
            }
            t = tb;
            if let Some(c) = event {
                at(c, &map);
            }
        }
        map
    }

    /// The discrete model with the delays `d`, at the control period `ts`.
    pub fn sample(&self, ts: f64, d: &Delays) -> Sampled {
        self.sample_with(ts, d, &mut Pieces::default())
    }

    /// [`Continuous::sample`], reusing (and adding to) the pieces of earlier samplings of
    /// this model.
    pub fn sample_with(&self, ts: f64, d: &Delays, pieces: &mut Pieces) -> Sampled {
        let tm = Timing::new(ts, d);
        let nc = self.a.nrows();
        let lu = tm.input_line();
        let lines: [usize; 3] = [0, 1, 2].map(|c| tm.sensor_line(c));
        let n = nc + lu + lines.iter().sum::<usize>();
        let mut names = self.names.clone();
        for j in 0..lu {
            names.push((format!("input.u[k-{}]", j + 1), "deg".into()));
        }
        let mut start = [0usize; 3];
        let mut next = nc + lu;
        for c in 0..3 {
            start[c] = next;
            let th = tm.sensors[c].1;
            for j in 0..lines[c] {
                let name = super::hardware::CHANNELS[c];
                let label = if th > 0.0 {
                    if j == 0 {
                        format!("sensor.{name}.sample[k]")
                    } else {
                        format!("sensor.{name}.sample[k-{j}]")
                    }
                } else {
                    format!("sensor.{name}.sample[k-{}]", j + 1)
                };
                names.push((label, super::hardware::UNITS[c].into()));
            }
            next += lines[c];
        }
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        // where w_new and w_old come from: the command itself (B) or a line entry
        let new_at = (tm.m_u > 0).then(|| nc + tm.m_u - 1);
        let old_at = (tm.theta_u > 0.0).then(|| nc + tm.m_u);
        // a row `r` of the hardware driven by `coefficient * map`
        let put = |a: &mut DMatrix<f64>, b: &mut DVector<f64>, r: usize, row: &dyn Fn(&Map) -> Row, map: &Map| {
            let (x, old, new) = row(map);
            for (j, v) in x.iter().enumerate() {
                a[(r, j)] += v;
            }
            if let Some(o) = old_at {
                a[(r, o)] += old;
            }
            match new_at {
                Some(i) => a[(r, i)] += new,
                None => b[r] += new,
            }
        };
        let mut samples: [Option<Map>; 3] = [None, None, None];
        let full = self.propagate(&tm, ts, pieces, |c, m| samples[c] = Some(m.clone()));
        for i in 0..nc {
            let row = |m: &Map| ((0..nc).map(|j| m.mx[(i, j)]).collect(), m.old[i], m.new[i]);
            put(&mut a, &mut b, i, &row, &full);
        }
        // the input line: u(k) enters, the rest shifts
        if lu > 0 {
            b[nc] = 1.0;
            for j in 1..lu {
                a[(nc + j, nc + j - 1)] = 1.0;
            }
        }
        let mut meas = self.taps;
        for c in 0..3 {
            let (m, th) = tm.sensors[c];
            let s0 = start[c];
            if th > 0.0 {
                let tap = self.taps[c];
                let map = samples[c].as_ref().expect("every split channel is sampled in the period");
                let row = |m: &Map| ((0..nc).map(|j| m.mx[(tap, j)]).collect(), m.old[tap], m.new[tap]);
                put(&mut a, &mut b, s0, &row, map);
                meas[c] = s0 + m;
            } else if m > 0 {
                a[(s0, self.taps[c])] = 1.0;
                meas[c] = s0 + m - 1;
            }
            for j in 1..lines[c] {
                a[(s0 + j, s0 + j - 1)] = 1.0;
            }
        }
        Sampled { a, b, meas, names }
    }

    /// The continuous state at `t_k + s` (`0 <= s <= Ts`) as a function of the discrete
    /// state `h(k)` and the command `u(k)`: `x_c = X h(k) + Y u(k)`.
    pub fn within(&self, ts: f64, d: &Delays, s: f64) -> (DMatrix<f64>, DVector<f64>) {
        let tm = Timing::new(ts, d);
        let nc = self.a.nrows();
        let n = nc + tm.input_line() + (0..3).map(|c| tm.sensor_line(c)).sum::<usize>();
        let map = self.propagate(&Timing { sensors: [(0, 0.0); 3], ..tm }, s, &mut Pieces::default(), |_, _| {});
        let mut x = DMatrix::zeros(nc, n);
        let mut y = DVector::zeros(nc);
        for i in 0..nc {
            for j in 0..nc {
                x[(i, j)] = map.mx[(i, j)];
            }
            if tm.theta_u > 0.0 {
                x[(i, nc + tm.m_u)] += map.old[i];
            }
            if tm.m_u > 0 {
                x[(i, nc + tm.m_u - 1)] += map.new[i];
            } else {
                y[i] += map.new[i];
            }
        }
        (x, y)
    }

    /// The times in `(0, Ts)` where the plant input switches (`θ_u`, if any).
    pub fn switches(&self, ts: f64, d: &Delays) -> Vec<f64> {
        let tm = Timing::new(ts, d);
        if tm.theta_u > 0.0 {
            vec![tm.theta_u]
        } else {
            vec![]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lag(a: f64, b: f64) -> Continuous {
        Continuous {
            a: DMatrix::from_element(1, 1, -a),
            b: DVector::from_element(1, b),
            taps: [0, 0, 0],
            names: vec![("x".into(), "-".into())],
            full: None,
        }
    }

    #[test]
    fn splits() {
        assert_eq!(split(0.0, 0.01), (0, 0.0));
        assert_eq!(split(0.01, 0.01), (1, 0.0));
        assert_eq!(split(0.03, 0.01), (3, 0.0));
        let (m, th) = split(0.0125, 0.01);
        assert_eq!(m, 1);
        assert!((th - 0.0025).abs() < 1e-15);
    }

    /// A first-order lag `x' = -a x + b w` with an input delay of `θ` (less than a period):
    /// the closed form `x(k+1) = e^{-a Ts} x + b/a (e^{-a (Ts - θ)} - e^{-a Ts}) w(k-1)
    /// + b/a (1 - e^{-a (Ts - θ)}) w(k)`; and a sensor delay of `θ`: the measurement at `t_k`
    /// is `x(t_k - θ) = e^{-a (Ts - θ)} x(k-1) + b/a (1 - e^{-a (Ts - θ)}) w(k-1)`.
    #[test]
    fn fractional_delays_have_the_closed_form() {
        let (a, b, ts, th) = (7.0, 3.0, 0.01, 0.0037);
        let c = lag(a, b);
        let e = |t: f64| (-a * t).exp();
        let s = c.sample(ts, &Delays { input: th, sensors: [0.0; 3] });
        assert_eq!(s.a.nrows(), 2);
        assert!((s.a[(0, 0)] - e(ts)).abs() < 1e-14);
        assert!((s.a[(0, 1)] - b / a * (e(ts - th) - e(ts))).abs() < 1e-14);
        assert!((s.b[0] - b / a * (1.0 - e(ts - th))).abs() < 1e-14);
        assert_eq!((s.a[(1, 0)], s.a[(1, 1)], s.b[1]), (0.0, 0.0, 1.0));
        assert_eq!(s.meas, [0, 0, 0]);
        // one and a half periods on the alpha sensor
        let s = c.sample(ts, &Delays { input: 0.0, sensors: [ts + th, 0.0, 0.0] });
        assert_eq!(s.a.nrows(), 3);
        assert_eq!(s.meas[0], 2);
        assert!((s.a[(1, 0)] - e(ts - th)).abs() < 1e-14);
        assert!((s.b[1] - b / a * (1.0 - e(ts - th))).abs() < 1e-14);
        assert_eq!(s.a[(2, 1)], 1.0);
        // two whole periods: the samples y(k-1), y(k-2)
        let s = c.sample(ts, &Delays { input: 0.0, sensors: [0.0, 2.0 * ts, 0.0] });
        assert_eq!((s.a.nrows(), s.meas[1], s.a[(1, 0)], s.a[(2, 1)]), (3, 2, 1.0, 1.0));
    }

    /// An input delay of exactly one period equals `θ -> Ts` of the fractional model.
    #[test]
    fn delay_is_continuous_across_a_period() {
        let c = lag(5.0, 2.0);
        let whole = c.sample(0.01, &Delays { input: 0.01, sensors: [0.0; 3] });
        let near = c.sample(0.01, &Delays { input: 0.01 * (1.0 - 1e-7), sensors: [0.0; 3] });
        let ev = |s: &Sampled| {
            let cl = &s.a - &s.b * nalgebra::RowDVector::from_fn(s.a.nrows(), |_, j| if j == 0 { 1.0 } else { 0.0 });
            super::super::statespace::eigenvalues(&cl).unwrap()[0].norm()
        };
        assert!((ev(&whole) - ev(&near)).abs() < 1e-6, "{} {}", ev(&whole), ev(&near));
    }
}
