//! The scenario's hardware as the linear model takes it: what is linearized, what is left
//! out (and why), and the continuous small-signal model of the truth plant with its
//! hardware.
//!
//! # What is linearized
//! * **Servo**: the paper's first-order lag, the second-order truth servo of
//!   [`crate::hardware::servo`] (its velocity state added, the time-constant uncertainty
//!   scaling it as in the nonlinear loop), or the lag in series with the second-order
//!   mode (`"lag+second-order"`: the mode's velocity and the lag's output added).
//! * **`[loop]`**: `input_gain` (a gain on the plant input) and `input_delay` (any
//!   delay: the held command reaches the plant `τ` later; [`super::sampled`]).
//! * **Sensors** (`[sensor.alpha]`, `[sensor.q]`, `[sensor.delta]`): the first-order
//!   filter `y' = (x - y) / T_f` (a state per filtered channel), the delay (any delay:
//!   the controller receives the chain's output at `t_k - τ`), and the bias, which moves
//!   the operating point (the controller tracks the measured angle).
//!
//! # What is not
//! Quantization, dropouts, the servo's rate and position limits and the command limit
//! are not linear (a saturation has no small-signal gain at the trim, where it is
//! inactive; a quantizer has none at all): [`LinearHardware::not_linearized`] names
//! each, with its value. Exogenous inputs (time-varying disturbances, gusts) and the
//! measurement noise are inputs of the loop, not parts of it: they do not change its
//! margins (the noise's effect is [`super::noise`]). Air-data noise of a scheduled
//! controller is not linearized either; an air-data bias is (the controllers are
//! scheduled at the measured condition). Refused: a `[flight]` profile (the plant moves
//! along it: there is no one operating point).
//!
//! # Continuous state
//! `x_c = [alpha, q, delta, (r: the second-order servo's or mode's velocity, deg/s),
//! (v: the lag's output before the mode, deg), (y_alpha, y_q, y_delta: the filter outputs
//! of the filtered channels)]`, input `w = input_gain u`
//! (deg). [`ContinuousModel::jacobian`] linearizes `x_c' = f(x_c, w)` by central
//! differences ([`super::linearize::step_for`]).

use nalgebra::{DMatrix, DVector};
use rpfc_core::Vector3;

use super::linearize::step_for;
use super::AnalysisError;
use crate::hardware::servo::SecondOrder;
use crate::plant::{Disturbance, Plant, ServoModel};
use crate::scenario::Scenario;

/// The channels, in measurement order.
pub const CHANNELS: [&str; 3] = ["alpha", "q", "delta"];
/// The channels' units.
pub const UNITS: [&str; 3] = ["deg", "deg/s", "deg"];

/// One sensor channel's linear part.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorLinear {
    /// Bias (the channel's unit).
    pub bias: f64,
    /// Filter time constant (s); 0: none.
    pub filter: f64,
    /// Delay (s).
    pub delay: f64,
}

/// The truth servo's dynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoDynamics {
    /// The paper's first-order lag.
    FirstOrder,
    /// The second-order servo, `wn` (rad/s, the time-constant uncertainty applied) and
    /// `zeta`.
    SecondOrder {
        /// Natural frequency (rad/s), scaled by `1 / (1 + Δτ)`.
        wn: f64,
        /// Damping ratio.
        zeta: f64,
    },
    /// The first-order lag (with its `Δτ`) in series with the mode `wn` (rad/s, not
    /// scaled) and `zeta`.
    LagSecondOrder {
        /// The mode's natural frequency (rad/s).
        wn: f64,
        /// The mode's damping ratio.
        zeta: f64,
    },
}

/// The linear elements of a scenario's hardware.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearHardware {
    /// The servo.
    pub servo: ServoDynamics,
    /// `[loop] input_gain`.
    pub input_gain: f64,
    /// `[loop] input_delay` (s).
    pub input_delay: f64,
    /// `[alpha, q, delta]`.
    pub sensors: [SensorLinear; 3],
    /// Air-data bias `[mach, altitude m]` a scheduled controller is told (with a
    /// `[flight]` condition), if any is nonzero.
    pub air_data_bias: Option<[f64; 2]>,
    /// What is linearized, one phrase each (empty: the paper's loop).
    pub linearized: Vec<String>,
    /// What is left out, and why.
    pub not_linearized: Vec<String>,
}

/// The delay of a sensor channel (s).
pub fn sensor_delay(channel: &crate::hardware::settings::SensorChannel, control_period: f64) -> f64 {
    channel.delay_s(control_period)
}

/// `s` (s) in milliseconds, rounded to 1 ns (`5 ms`, not `5.000000000000001 ms`).
fn ms(s: f64) -> String {
    format!("{} ms", (s * 1e6).round() / 1e3)
}

impl LinearHardware {
    /// The linear hardware of `scenario` flown on `plant` (its `Δτ` scales the
    /// second-order servo), or the refusal naming what cannot be linearized.
    pub fn of(scenario: &Scenario, plant: &Plant) -> Result<Self, AnalysisError> {
        if scenario.flight.as_ref().is_some_and(|f| f.is_profile()) {
            return Err(AnalysisError::Unmodelled(
                "a [flight] profile (the plant moves along it: no operating point; give a fixed [flight] mach and altitude)"
                    .into(),
            ));
        }
        let ts = scenario.control_period;
        let mut linearized = Vec::new();
        let mut not = Vec::new();
        let s = &scenario.servo;
        let servo = match (s.model, s.natural_frequency, s.damping) {
            (ServoModel::SecondOrder, Some(wn), Some(zeta)) => {
                linearized.push(format!("second-order servo {} rad/s, damping {}", wn, zeta));
                ServoDynamics::SecondOrder { wn: wn / (1.0 + plant.uncertainty().tau), zeta }
            }
            (ServoModel::LagSecondOrder, Some(wn), Some(zeta)) => {
                linearized.push(format!(
                    "first-order lag {} then second-order mode {} rad/s, damping {}",
                    ms((1.0 + plant.uncertainty().tau) * plant.airframe().tau()),
                    wn,
                    zeta
                ));
                ServoDynamics::LagSecondOrder { wn, zeta }
            }
            _ => ServoDynamics::FirstOrder,
        };
        let lp = &scenario.loop_settings;
        if lp.input_gain != 1.0 {
            linearized.push(format!("input gain {}", lp.input_gain));
        }
        if lp.input_delay > 0.0 {
            linearized.push(format!("input delay {}", ms(lp.input_delay)));
        }
        let mut sensors = [SensorLinear::default(); 3];
        for (i, ch) in scenario.sensor.channels().into_iter().enumerate() {
            let Some(c) = ch else { continue };
            let (name, unit) = (CHANNELS[i], UNITS[i]);
            let lin = SensorLinear { bias: c.bias, filter: c.filter_time_constant, delay: sensor_delay(c, ts) };
            if lin.bias != 0.0 {
                linearized.push(format!("{name} sensor bias {} {unit}", c.bias));
            }
            if lin.filter > 0.0 {
                linearized.push(format!("{name} sensor filter {}", ms(lin.filter)));
            }
            if lin.delay > 0.0 && c.delay > 0 {
                linearized.push(format!("{name} sensor delay {} ({} control periods)", ms(lin.delay), c.delay));
            } else if lin.delay > 0.0 {
                linearized.push(format!("{name} sensor delay {} (delay_time)", ms(lin.delay)));
            }
            if c.quantization > 0.0 {
                not.push(format!(
                    "{name} quantization {} {unit} (a quantizer has no small-signal gain)",
                    c.quantization
                ));
            }
            if c.dropout_rate > 0.0 {
                not.push(format!("{name} dropouts, rate {} (lost samples: not a linear element)", c.dropout_rate));
            }
            if !c.dropouts.is_empty() {
                not.push(format!(
                    "{name} dropouts at {} instants (lost samples: not a linear element)",
                    c.dropouts.len()
                ));
            }
            sensors[i] = lin;
        }
        let mut air_data_bias = None;
        if let Some(plan) = &scenario.flight {
            let (m, h) = (plan.mach_sensor, plan.altitude_sensor);
            if m.bias != 0.0 || h.bias != 0.0 {
                linearized.push(format!("air-data bias: Mach {}, altitude {} m", m.bias, h.bias));
                air_data_bias = Some([m.bias, h.bias]);
            }
            if m.noise > 0.0 || h.noise > 0.0 {
                not.push("air-data noise (the controllers' schedule jitters: not a loop element)".into());
            }
        }
        not.push(format!("servo position limit ±{} deg (inactive at the trim)", s.position_limit));
        not.push(format!("servo rate limit ±{} deg/s (inactive at the trim)", s.rate_limit));
        not.push(format!("command limit ±{} deg (inactive at the trim)", s.command_limit));
        for (i, d) in scenario.disturbance_signals.iter().enumerate() {
            if d.is_some() {
                not.push(format!("time-varying [disturbance] d{} (an exogenous input, not part of the loop)", i + 1));
            }
        }
        if scenario.gust.is_some() {
            not.push("[gust] (an exogenous input, not part of the loop)".into());
        }
        Ok(Self {
            servo,
            input_gain: lp.input_gain,
            input_delay: lp.input_delay,
            sensors,
            air_data_bias,
            linearized,
            not_linearized: not,
        })
    }

    /// No element beyond the paper's loop: first-order servo, unit input gain, no delay,
    /// ideal sensors.
    pub fn is_ideal(&self) -> bool {
        self.servo == ServoDynamics::FirstOrder
            && self.input_gain == 1.0
            && self.input_delay == 0.0
            && self.sensors.iter().all(|s| *s == SensorLinear::default())
            && self.air_data_bias.is_none()
    }

    /// The sensor biases `[alpha, q, delta]`.
    pub fn biases(&self) -> [f64; 3] {
        self.sensors.map(|s| s.bias)
    }

    /// The delays `[input, alpha, q, delta]` (s).
    pub fn delays(&self) -> super::sampled::Delays {
        super::sampled::Delays { input: self.input_delay, sensors: self.sensors.map(|s| s.delay) }
    }

    /// The plant the operating point is searched on: `plant` with the servo's static
    /// response (the fin's steady offset under `Δd3`) given to the first-order lag. The
    /// dynamic elements (filters, delays, the servo's modes) do not move the equilibrium;
    /// this plant has exactly the equilibrium of the hardware loop, and the paper's
    /// dynamics (the settling simulation converges wherever the paper's loop does).
    pub fn trim_plant(&self, plant: &Plant) -> Plant {
        match self.servo {
            // the lag's equilibrium, delta = v = u + tau' d3, is the first-order model's
            ServoDynamics::FirstOrder | ServoDynamics::LagSecondOrder { .. } => *plant,
            ServoDynamics::SecondOrder { wn, zeta } => {
                let tau = (1.0 + plant.uncertainty().tau) * plant.airframe().tau();
                let d = plant.disturbance();
                let d3 = d.d3 * (2.0 * zeta / wn) / tau;
                Plant::new(*plant.airframe(), *plant.uncertainty(), Disturbance { d3, ..*d }, *plant.servo())
            }
        }
    }
}

/// The continuous small-signal model `x_c' = f(x_c, w)` of the plant with its hardware.
#[derive(Debug, Clone)]
pub struct ContinuousModel {
    plant: Plant,
    servo: Option<SecondOrder>,
    /// The filtered channels and their time constants.
    filters: Vec<(usize, f64)>,
}

impl ContinuousModel {
    /// The model of `plant` with `hw`.
    pub fn new(plant: &Plant, hw: &LinearHardware) -> Self {
        let servo = match hw.servo {
            ServoDynamics::FirstOrder => None,
            // wn already scaled: no further Δτ
            ServoDynamics::SecondOrder { wn, zeta } => Some(SecondOrder::new(wn, zeta, 0.0)),
            ServoDynamics::LagSecondOrder { wn, zeta } => Some(SecondOrder::after_lag(wn, zeta)),
        };
        let filters = (0..3).filter(|&i| hw.sensors[i].filter > 0.0).map(|i| (i, hw.sensors[i].filter)).collect();
        Self { plant: *plant, servo, filters }
    }

    /// The number of continuous states.
    pub fn order(&self) -> usize {
        3 + self.servo_states() + self.filters.len()
    }

    /// The number of the servo's own states.
    fn servo_states(&self) -> usize {
        self.servo.map_or(0, |s| s.states())
    }

    /// The state each measurement channel reads: the filter's output, or the plant state.
    pub fn taps(&self) -> [usize; 3] {
        let first = 3 + self.servo_states();
        let mut taps = [0, 1, 2];
        for (k, &(i, _)) in self.filters.iter().enumerate() {
            taps[i] = first + k;
        }
        taps
    }

    /// The states' names and units.
    pub fn names(&self) -> Vec<(String, String)> {
        let mut v: Vec<(String, String)> = [("plant.alpha", "deg"), ("plant.q", "deg/s"), ("plant.delta", "deg")]
            .iter()
            .map(|(n, u)| (n.to_string(), u.to_string()))
            .collect();
        if let Some(s) = &self.servo {
            v.push(("servo.rate".into(), "deg/s".into()));
            if s.has_lag() {
                v.push(("servo.lag".into(), "deg".into()));
            }
        }
        for &(i, _) in &self.filters {
            v.push((format!("sensor.{}.filter", CHANNELS[i]), UNITS[i].into()));
        }
        v
    }

    /// The index of the fin position `delta` (deg).
    pub const DELTA: usize = 2;

    /// `f(x_c, w)`.
    pub fn derivative(&self, xc: &[f64], w: f64) -> DVector<f64> {
        let held = self.plant.with_command(w);
        let x = Vector3::new(xc[0], xc[1], xc[2]);
        let mut out = DVector::zeros(self.order());
        let mut next = 3;
        match &self.servo {
            None => {
                let d = held.derivative(&x);
                out[0] = d.x;
                out[1] = d.y;
                out[2] = d.z;
            }
            Some(s) => {
                let v = if s.has_lag() { xc[4] } else { 0.0 };
                let d = s.derivative(&held, w, &SecondOrder::pack(&x, &[xc[3], v]));
                next = 3 + s.states();
                out.as_mut_slice()[..next].copy_from_slice(&d.as_slice()[..next]);
            }
        }
        for (k, &(i, tf)) in self.filters.iter().enumerate() {
            out[next + k] = (xc[i] - xc[next + k]) / tf;
        }
        out
    }

    /// The equilibrium extending the plant state `x` under the plant input `w`: the
    /// servo's velocity holding the fin still, the filters at their inputs.
    pub fn equilibrium(&self, x: &Vector3, w: f64) -> DVector<f64> {
        let mut xc = DVector::zeros(self.order());
        xc[0] = x.x;
        xc[1] = x.y;
        xc[2] = x.z;
        let mut next = 3;
        match &self.servo {
            Some(s) if s.has_lag() => {
                // the mode at rest on the lag's output, the fin
                xc[4] = x.z;
                next = 5;
            }
            Some(_) => {
                xc[3] = -self.plant.with_command(w).servo_disturbance(w);
                next = 4;
            }
            None => {}
        }
        for (k, &(i, _)) in self.filters.iter().enumerate() {
            xc[next + k] = x[i];
        }
        xc
    }

    /// `(A_c, B_c)`: the Jacobians of `f` at `(x_c, w)` (central differences).
    pub fn jacobian(&self, xc: &DVector<f64>, w: f64) -> Result<(DMatrix<f64>, DVector<f64>), AnalysisError> {
        let n = self.order();
        let mut a = DMatrix::zeros(n, n);
        for j in 0..n {
            let h = step_for(xc[j]);
            let (mut xp, mut xm) = (xc.clone(), xc.clone());
            xp[j] += h;
            xm[j] -= h;
            let col = (self.derivative(xp.as_slice(), w) - self.derivative(xm.as_slice(), w)) / (xp[j] - xm[j]);
            a.set_column(j, &col);
        }
        let h = step_for(w);
        let b = (self.derivative(xc.as_slice(), w + h) - self.derivative(xc.as_slice(), w - h)) / ((w + h) - (w - h));
        if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
            return Err(AnalysisError::Linearize(super::linearize::LinearizeError::NonFinite));
        }
        Ok((a, b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(extra: &str) -> Scenario {
        super::super::scenario_with("fig2", extra)
    }

    #[test]
    fn lists_what_is_and_is_not_linearized() {
        let sc = with(
            "[sensor.alpha]\nbias = 0.2\nquantization = 0.01\nfilter_time_constant = 0.005\n[sensor.delta]\ndelay = 1\n[loop]\ninput_delay = 0.002\n",
        );
        let hw = LinearHardware::of(&sc, &sc.plant()).unwrap();
        assert!(!hw.is_ideal());
        let lin = hw.linearized.join("; ");
        for want in
            ["alpha sensor bias 0.2 deg", "alpha sensor filter 5 ms", "delta sensor delay 10 ms", "input delay 2 ms"]
        {
            assert!(lin.contains(want), "{lin}");
        }
        let not = hw.not_linearized.join("; ");
        assert!(not.contains("alpha quantization 0.01 deg") && not.contains("servo rate limit ±250"), "{not}");
        assert_eq!(hw.sensors[2].delay, 0.01);
        let ideal = LinearHardware::of(&Scenario::load("fig2").unwrap(), &sc.plant()).unwrap();
        assert!(ideal.is_ideal() && ideal.linearized.is_empty());
    }

    /// The equilibrium of the second-order servo under `Δd3` is the trim plant's: the
    /// fin's static offset `2 zeta / wn d3` given to the first-order lag.
    #[test]
    fn trim_plant_has_the_equilibrium_of_the_hardware() {
        let sc = with("[servo]\nmodel = \"second-order\"\nnatural_frequency = 150.0\ndamping = 0.7\n");
        let plant = sc.plant();
        let hw = LinearHardware::of(&sc, &plant).unwrap();
        let model = ContinuousModel::new(&plant, &hw);
        let surrogate = hw.trim_plant(&plant);
        let (x, w) = (Vector3::new(3.0, 1.0, 0.0), 0.7);
        // the surrogate's static fin position
        let delta = w + (1.0 + plant.uncertainty().tau) * plant.airframe().tau() * surrogate.disturbance().d3;
        let xc = model.equilibrium(&Vector3::new(x.x, x.y, delta), w);
        let f = model.derivative(xc.as_slice(), w);
        assert!(f[2].abs() < 1e-12 && f[3].abs() < 1e-9, "{f}");
    }
}
