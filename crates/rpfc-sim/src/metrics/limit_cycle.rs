//! Limit-cycle detection, online, in bounded memory: every run's `limit_cycle` metrics.
//!
//! # Definition
//! A run **limit-cycles** when its tracking error `e = alpha - alpha_c` or its fin
//! deflection `delta` (the true servo position) holds a sustained oscillation of one
//! frequency that nothing in the scenario forces:
//!
//! 1. **Swings.** The signal's extrema are found with a hysteresis of `H` (deg): a peak is
//!    confirmed once the signal has fallen `H` below it, a trough once it has risen `H`
//!    above it. Every half-swing between consecutive extrema is thus at least `H` peak to
//!    peak, and a wiggle smaller than `H` is never a swing. `H` is [`THRESHOLD_FIN`]
//!    (1.5 deg) for the fin and [`THRESHOLD_E`] (1 deg) for `e`.
//! 2. **One frequency for at least five periods.** A window is the last `2 n + 1`
//!    extrema, `n` the fewest periods, at least [`CYCLES`] (5), that span
//!    [`MIN_DURATION`] (0.5 s); its period `P` is their time span over `n`. The window is
//!    periodic when `1 / P` lies between [`MIN_FREQUENCY`] (0.5 Hz) and the Nyquist
//!    frequency `1 / (2 Ts)`, when every period in it (an extremum to the second next) is
//!    within `P (1 ± 0.15)` give or take one control period (the sampling of the extrema),
//!    and when its smallest half-swing is at least 0.6 times its largest (a decaying
//!    ring-down or narrow-band noise is not a limit cycle).
//! 3. **Not forced.** A window whose frequency is within 10 % of a harmonic (1st to 3rd)
//!    of a periodic input of the scenario (a sine command, a sine disturbance) is the
//!    forced response, not a limit cycle.
//! 4. **Cut short by a command step** (the fin only). When the command steps
//!    ([`crate::reference::ReferenceSignal::step_times`]) with no episode going and the
//!    fin's last extremum within one period of the step, the window of the fewest
//!    periods, at least [`CUT_CYCLES`] (2), that span [`MIN_DURATION`] before the step
//!    counts if it passes a stricter test: every period within `P (1 ± 0.10)` give or
//!    take one control period, every half-swing at least twice the hysteresis and at
//!    least 0.8 times the largest (undamped), and not forced. The episode it opens goes on
//!    while its 2-period windows pass the same test. Eq 27's constant segments last 2 s,
//!    too short for five periods below 2.5 Hz: IOL + ESO at Mach 4 / 0 m (fig2's plant),
//!    whose loop is unstable near alpha = 0, oscillates at 1.26 Hz for 2.5 periods in
//!    the 4-6 s segment at 0 deg, then eq 27's sine forces it irregularly; this rule flags
//!    it (fin 1.26 Hz, ±2.68 deg, 4.02 to 6.01 s). On `e` the same rule would flag
//!    PFC + NDO in fig7 (2.17 Hz, ±1.74 deg, 0.80 to 1.72 s, while the fin saturates on
//!    eq 28's 25 deg), so `e` keeps rules 1 to 3 only. With the rule, no run of fig2 to
//!    fig7 changes (every controller, seeds 1 to 20).
//!
//! The run's limit cycle is the first episode of consecutive periodic windows of one
//! signal (the fin's when both start at once). It is reported by its signal, its start
//! (the first extremum of its first window, s), its end (the last extremum of its last
//! window, s), its frequency (half-swings over twice the duration, Hz) and its amplitude
//! (half the mean peak-to-peak of its half-swings, deg).
//!
//! Why the fin and not the command: the command of PFC + NDO carries the sensor noise at
//! up to 13 deg peak to peak at 30 Hz (its NDO passes the noise to the fin command), the
//! band where the rate-limited limit cycles of a fast servo sit, so no threshold on `u`
//! separates them; the servo's lag filters that noise out of the fin.
//!
//! # The thresholds, in numbers
//! The largest hysteresis at which the detector flags the paper's noisy runs (fig4 to
//! fig7, seeds 1 to 20; fig2 and fig3 are noise-free) is, for the fin: PFC + NDO 1.08 deg,
//! IOL + ESO 1.08, SDRE 0.35, PFC 0.24; for `e`: 0 for PFC + NDO, PFC and SDRE (outside
//! fig6), IOL + ESO 2.14 (fig6, a real 3.2 Hz oscillation of alpha while the fin is
//! saturated, as SDRE's). The limit cycles to flag: the pure second-order servo of
//! 150 rad/s, fin at 1.94 (PFC, 33 Hz), 2.04 (SDRE, 33 Hz), 4.24 (PFC + NDO, 25 Hz), 9.26
//! deg (IOL + ESO, 12.5 Hz); SDRE in fig6, `e` at 9.72 deg (3.1 Hz, 0.2 to 2 s). The fin's
//! 1.5 deg sits between 1.08 and 1.94 (a factor 1.4 from the noise, 1.3 from the weakest
//! servo limit cycle: a narrow gap, the tests hold the noise below 0.75 times the thresholds);
//! `e`'s 1 deg is 9.7 times below SDRE's oscillation.
//!
//! Memory: the last `2 · 32 + 1` extrema and the episode's sums, whatever the run's
//! length; each sample costs a few comparisons.

use serde::Serialize;

/// Periods a window spans.
pub const CYCLES: usize = 5;
/// The lowest frequency of a limit cycle (Hz).
pub const MIN_FREQUENCY: f64 = 0.5;
/// Hysteresis of the fin's swings (deg peak to peak).
pub const THRESHOLD_FIN: f64 = 1.5;
/// Hysteresis of the tracking error's swings (deg peak to peak).
pub const THRESHOLD_E: f64 = 1.0;
/// Relative tolerance of each period against the window's (module documentation).
const PERIOD_TOLERANCE: f64 = 0.15;
/// Smallest half-swing over the largest, in a window.
const SWING_RATIO: f64 = 0.6;
/// Relative distance to a forcing harmonic within which a window is forced.
const FORCED_TOLERANCE: f64 = 0.1;
/// Harmonics of a forcing frequency that count as forced.
const FORCED_HARMONICS: u32 = 3;
/// Periods a window cut short by a command step spans, at least.
pub const CUT_CYCLES: usize = 2;
/// Smallest half-swing over the largest, in a window cut short by a command step.
const CUT_SWING_RATIO: f64 = 0.8;
/// Smallest half-swing over the hysteresis, in a window cut short by a command step.
const CUT_SWING_FACTOR: f64 = 2.0;
/// Relative tolerance of each period, in a window cut short by a command step.
const CUT_PERIOD_TOLERANCE: f64 = 0.1;

/// The shortest window (s): at least this long and at least [`CYCLES`] periods.
pub const MIN_DURATION: f64 = 0.5;
/// Most periods a window spans (a window at the Nyquist frequency of a 10 ms loop spans
/// 25 periods in [`MIN_DURATION`]).
const MAX_CYCLES: usize = 32;
const RING: usize = 2 * MAX_CYCLES + 1;

/// Which signal oscillates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Signal {
    /// The fin deflection delta (the true servo position).
    Fin,
    /// The tracking error alpha - alpha_c.
    TrackingError,
}

impl Signal {
    /// The name written in files (`u`, `tracking_error`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Fin => "fin",
            Self::TrackingError => "tracking_error",
        }
    }

    /// From its name.
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "fin" => Some(Self::Fin),
            "tracking_error" => Some(Self::TrackingError),
            _ => None,
        }
    }
}

/// A detected limit cycle (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LimitCycle {
    /// The signal that oscillates.
    pub signal: Signal,
    /// Frequency (Hz).
    pub frequency: f64,
    /// Half the mean peak-to-peak (deg).
    pub amplitude: f64,
    /// When it starts (s): its first extremum.
    pub start: f64,
    /// When it ends (s): its last extremum (the run's end if it lasts).
    pub end: f64,
}

/// The episode being followed.
#[derive(Debug, Clone, Copy)]
struct Episode {
    /// Opened by a window cut short by a command step (it goes on while its
    /// [`CUT_CYCLES`]-period windows stay periodic).
    cut: bool,
    start: f64,
    end: f64,
    swings: usize,
    swing_sum: f64,
}

/// The detector of one signal.
#[derive(Debug, Clone)]
pub struct Detector {
    signal: Signal,
    hysteresis: f64,
    ts: f64,
    forced: Vec<f64>,
    /// The command's step times (s), increasing, and the next one to come.
    steps: Vec<f64>,
    next_step: usize,
    /// 0 before the first extremum; +1 rising (a peak is followed), -1 falling.
    dir: i8,
    /// Before the first extremum: the running minimum and maximum with their times.
    lo: (f64, f64),
    hi: (f64, f64),
    /// The extremum being followed `(t, value)`.
    cand: (f64, f64),
    /// The last confirmed extrema, `(t, value)`, `len` of them, oldest at `head`.
    ring: [(f64, f64); RING],
    len: usize,
    head: usize,
    episode: Option<Episode>,
    found: Option<LimitCycle>,
}

impl Detector {
    /// A detector of `signal` with hysteresis `hysteresis` (deg) at control period `ts`,
    /// ignoring windows forced at `forced` (Hz, with their harmonics).
    pub fn new(signal: Signal, hysteresis: f64, ts: f64, forced: Vec<f64>) -> Self {
        Self {
            signal,
            hysteresis,
            ts,
            forced,
            steps: Vec::new(),
            next_step: 0,
            dir: 0,
            lo: (0.0, f64::INFINITY),
            hi: (0.0, f64::NEG_INFINITY),
            cand: (0.0, 0.0),
            ring: [(0.0, 0.0); RING],
            len: 0,
            head: 0,
            episode: None,
            found: None,
        }
    }

    /// The same detector told the command's step times `steps` (s): an oscillation a step
    /// cuts short is judged on [`CUT_CYCLES`] periods (see the module documentation).
    pub fn with_steps(mut self, mut steps: Vec<f64>) -> Self {
        steps.retain(|t| t.is_finite() && *t > 0.0);
        steps.sort_by(f64::total_cmp);
        self.steps = steps;
        self
    }

    /// Whether a limit cycle has been found (and closed: a later one is not looked for).
    pub fn done(&self) -> bool {
        self.found.is_some()
    }

    /// One sample `v` at time `t`.
    #[inline]
    pub fn record(&mut self, t: f64, v: f64) {
        if self.found.is_some() {
            return;
        }
        while self.next_step < self.steps.len() && t >= self.steps[self.next_step] - 1e-9 {
            let step = self.steps[self.next_step];
            self.next_step += 1;
            self.at_step(step);
        }
        let h = self.hysteresis;
        match self.dir {
            0 => {
                if v < self.lo.1 {
                    self.lo = (t, v);
                }
                if v > self.hi.1 {
                    self.hi = (t, v);
                }
                if self.hi.1 - v >= h {
                    // the maximum is a peak: now falling
                    self.confirm(self.hi);
                    self.dir = -1;
                    self.cand = (t, v);
                } else if v - self.lo.1 >= h {
                    self.confirm(self.lo);
                    self.dir = 1;
                    self.cand = (t, v);
                }
            }
            1 => {
                if v > self.cand.1 {
                    self.cand = (t, v);
                } else if self.cand.1 - v >= h {
                    self.confirm(self.cand);
                    self.dir = -1;
                    self.cand = (t, v);
                }
            }
            _ => {
                if v < self.cand.1 {
                    self.cand = (t, v);
                } else if v - self.cand.1 >= h {
                    self.confirm(self.cand);
                    self.dir = 1;
                    self.cand = (t, v);
                }
            }
        }
    }

    fn at(&self, i: usize) -> (f64, f64) {
        self.ring[(self.head + i) % RING]
    }

    /// A confirmed extremum: into the ring, then the window test.
    fn confirm(&mut self, e: (f64, f64)) {
        if self.len < RING {
            self.ring[(self.head + self.len) % RING] = e;
            self.len += 1;
        } else {
            self.ring[self.head] = e;
            self.head = (self.head + 1) % RING;
        }
        let mut periodic = self.window().is_some_and(|n| self.is_periodic(n, false));
        if !periodic && self.episode.is_some_and(|ep| ep.cut) {
            periodic = self.cut_window().is_some_and(|n| self.is_periodic(n, true));
        }
        match (&mut self.episode, periodic) {
            (Some(ep), true) => {
                let before = self.ring[(self.head + self.len - 2) % RING];
                ep.end = e.0;
                ep.swings += 1;
                ep.swing_sum += (e.1 - before.1).abs();
            }
            (None, true) => {
                let n = self.window().unwrap_or(CYCLES);
                let first = self.len - 1 - 2 * n;
                let mut sum = 0.0;
                for i in first + 1..self.len {
                    sum += (self.at(i).1 - self.at(i - 1).1).abs();
                }
                self.episode =
                    Some(Episode { cut: false, start: self.at(first).0, end: e.0, swings: 2 * n, swing_sum: sum });
            }
            (Some(_), false) => self.close(),
            (None, false) => {}
        }
    }

    /// The periods of the window that ends at the newest extremum: the fewest, at least
    /// [`CYCLES`], that span [`MIN_DURATION`]; `None` while the ring holds too few.
    fn window(&self) -> Option<usize> {
        let last = self.at(self.len - 1).0;
        (CYCLES..=MAX_CYCLES)
            .take_while(|n| 2 * n < self.len)
            .find(|&n| last - self.at(self.len - 1 - 2 * n).0 >= MIN_DURATION - 1e-9)
    }

    /// The periods of the window cut short: the fewest, at least [`CUT_CYCLES`], that
    /// span [`MIN_DURATION`]; `None` while the ring holds too few.
    fn cut_window(&self) -> Option<usize> {
        let last = self.at(self.len - 1).0;
        (CUT_CYCLES..=MAX_CYCLES)
            .take_while(|n| 2 * n < self.len)
            .find(|&n| last - self.at(self.len - 1 - 2 * n).0 >= MIN_DURATION - 1e-9)
    }

    /// A command step at `step` (s): with no episode going, the window of the extrema
    /// before it, if still oscillating when the step comes (its last extremum within one
    /// period of the step), periodic over [`CUT_CYCLES`] periods by the stricter test
    /// (every period within 10 %, every half-swing at least twice the hysteresis and 0.8
    /// times the largest: undamped), opens an episode.
    fn at_step(&mut self, step: f64) {
        if self.episode.is_some() || self.len == 0 {
            return;
        }
        let Some(n) = self.cut_window() else { return };
        let first = self.len - 1 - 2 * n;
        let last = self.at(self.len - 1).0;
        let period = (last - self.at(first).0) / n as f64;
        if step - last > period + self.ts || !self.is_periodic(n, true) {
            return;
        }
        let mut sum = 0.0;
        for i in first + 1..self.len {
            sum += (self.at(i).1 - self.at(i - 1).1).abs();
        }
        self.episode = Some(Episode { cut: true, start: self.at(first).0, end: last, swings: 2 * n, swing_sum: sum });
    }

    /// Whether the last `n` periods are periodic, by the stricter test of a window cut short
    /// by a command step when `cut` (see the module documentation).
    fn is_periodic(&self, n: usize, cut: bool) -> bool {
        let (tolerance, swing_ratio, min_swing) = if cut {
            (CUT_PERIOD_TOLERANCE, CUT_SWING_RATIO, CUT_SWING_FACTOR * self.hysteresis)
        } else {
            (PERIOD_TOLERANCE, SWING_RATIO, 0.0)
        };
        let first = self.len - 1 - 2 * n;
        let period = (self.at(self.len - 1).0 - self.at(first).0) / n as f64;
        let nyquist_period = 2.0 * self.ts;
        if !(period > 0.0 && period * MIN_FREQUENCY <= 1.0 + 1e-9 && period >= nyquist_period * (1.0 - 1e-9)) {
            return false;
        }
        let slack = tolerance * period + self.ts;
        for i in first + 2..self.len {
            let p = self.at(i).0 - self.at(i - 2).0;
            if (p - period).abs() > slack {
                return false;
            }
        }
        let (mut smallest, mut largest) = (f64::INFINITY, 0.0f64);
        for i in first + 1..self.len {
            let s = (self.at(i).1 - self.at(i - 1).1).abs();
            smallest = smallest.min(s);
            largest = largest.max(s);
        }
        if smallest < swing_ratio * largest || smallest < min_swing {
            return false;
        }
        let f = 1.0 / period;
        !self.forced.iter().any(|&g| {
            (1..=FORCED_HARMONICS).any(|k| {
                let gk = g * f64::from(k);
                (f - gk).abs() <= FORCED_TOLERANCE * gk
            })
        })
    }

    fn close(&mut self) {
        if let Some(ep) = self.episode.take() {
            let duration = ep.end - ep.start;
            self.found = Some(LimitCycle {
                signal: self.signal,
                frequency: ep.swings as f64 / (2.0 * duration),
                amplitude: ep.swing_sum / ep.swings as f64 / 2.0,
                start: ep.start,
                end: ep.end,
            });
        }
    }

    /// The limit cycle found, if any (an episode still going at the run's end ends at its
    /// last extremum).
    pub fn finish(mut self) -> Option<LimitCycle> {
        self.close();
        self.found
    }
}

/// The two detectors of a run: the fin and the tracking error.
#[derive(Debug, Clone)]
pub struct LimitCycles {
    fin: Detector,
    e: Detector,
}

impl LimitCycles {
    /// The detectors for control period `ts`, with the forcing frequencies `forced` (Hz)
    /// and the command's step times `steps` (s, for the fin's).
    pub fn new(ts: f64, forced: Vec<f64>, steps: Vec<f64>) -> Self {
        Self {
            fin: Detector::new(Signal::Fin, THRESHOLD_FIN, ts, forced.clone()).with_steps(steps.clone()),
            // the cut rule is the fin's only (the module documentation)
            e: Detector::new(Signal::TrackingError, THRESHOLD_E, ts, forced),
        }
    }

    /// One control instant: time, tracking error, fin deflection.
    #[inline]
    pub fn record(&mut self, t: f64, e: f64, fin: f64) {
        self.fin.record(t, fin);
        self.e.record(t, e);
    }

    /// The run's limit cycle: the earlier of the two (the fin's when they start at once).
    pub fn finish(self) -> Option<LimitCycle> {
        match (self.fin.finish(), self.e.finish()) {
            (Some(a), Some(b)) => Some(if b.start < a.start { b } else { a }),
            (a, b) => a.or(b),
        }
    }
}

/// The frequencies (Hz) at which `scenario` forces the loop periodically: a sine command
/// (eq 27's 10 sin(2π t / 3) from 6 s, a `sine` reference) and sine disturbances.
pub fn forced_frequencies(scenario: &crate::scenario::Scenario) -> Vec<f64> {
    use crate::hardware::settings::DisturbanceSignal as D;
    use crate::reference::ReferenceSignal as R;
    let mut out = Vec::new();
    match &scenario.reference {
        R::Eq27 => out.push(1.0 / 3.0),
        R::Sine { frequency, .. } => out.push(*frequency),
        _ => {}
    }
    for s in scenario.disturbance_signals.iter().flatten() {
        if let D::Sine { frequency, .. } = s {
            out.push(*frequency);
        }
    }
    out.retain(|f| *f > 0.0);
    out
}
