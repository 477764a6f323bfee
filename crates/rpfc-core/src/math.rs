//! Scalar math for `no_std` (thin wrappers over `libm`), so the rest of the core reads
//! like ordinary Rust.

/// Degrees to radians.
pub const DEG2RAD: f64 = core::f64::consts::PI / 180.0;

/// `cos(x)`, x in radians.
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// `sin(x)`, x in radians.
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// `e^x`.
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// Square root.
#[inline]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

/// `x^y`.
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// `x` rounded to the nearest integer, halves away from zero.
#[inline]
pub fn round(x: f64) -> f64 {
    libm::round(x)
}

/// The largest integer not above `x`.
#[inline]
pub fn floor(x: f64) -> f64 {
    libm::floor(x)
}

/// Base-2 logarithm.
#[inline]
pub fn log2(x: f64) -> f64 {
    libm::log2(x)
}

/// `x` clipped to `[-limit, limit]` (`limit >= 0`). A NaN `x` gives 0.
#[inline]
pub fn clip(x: f64, limit: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else {
        x
    }
}

/// Coefficients of the Taylor series of cos: `(-1)^k / (2k)!`, k = 0..=11.
const COS_TAYLOR: [f64; 12] = [
    1.0,
    -0.5,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40320.0,
    -1.0 / 3628800.0,
    1.0 / 479001600.0,
    -1.0 / 87178291200.0,
    1.0 / 20922789888000.0,
    -1.0 / 6402373705728000.0,
    1.0 / 2432902008176640000.0,
    -1.0 / 1124000727777607680000.0,
];

/// `cos(alpha)` for alpha in **degrees**: a Taylor polynomial evaluated by Estrin's
/// scheme, of degree 14 on |alpha| <= 30 deg (the flight envelope, where the truncation
/// error is below 2e-18) and of degree 22 on 30 < |alpha| <= 90 deg (below 1e-19), so the
/// result is within a few ulp of the correctly rounded cosine; `libm::cos` elsewhere.
/// Several times cheaper than the library call, and it is on every hot path (the SDC
/// matrix, the NDO, the truth plant).
#[inline]
pub fn cos_deg(alpha: f64) -> f64 {
    let x = alpha * DEG2RAD;
    // Estrin's scheme: short dependency chains (the RK4 stages are sequential, so
    // latency, not throughput, bounds the plant's speed)
    let c = &COS_TAYLOR;
    let y = x * x;
    let y2 = y * y;
    let y4 = y2 * y2;
    let p0 = c[0] + c[1] * y;
    let p1 = c[2] + c[3] * y;
    let p2 = c[4] + c[5] * y;
    let p3 = c[6] + c[7] * y;
    let q0 = p0 + p1 * y2;
    let q1 = p2 + p3 * y2;
    if alpha.abs() <= 30.0 {
        q0 + q1 * y4
    } else if alpha.abs() <= 90.0 {
        cos_wide(y, y2, y4, q0 + q1 * y4)
    } else {
        cos_cold(x)
    }
}

/// The degree-22 tail of [`cos_deg`] for 30 < |alpha| <= 90 deg, given `y = x^2`, `y^2`,
/// `y^4` and the degree-14 head.
#[inline(never)]
fn cos_wide(y: f64, y2: f64, y4: f64, head: f64) -> f64 {
    let c = &COS_TAYLOR;
    let y8 = y4 * y4;
    let p4 = c[8] + c[9] * y;
    let p5 = c[10] + c[11] * y;
    head + (p4 + p5 * y2) * y8
}

/// The library cosine, out of line (|alpha| > 90 deg is rare: a diverging run).
#[cold]
#[inline(never)]
fn cos_cold(x: f64) -> f64 {
    cos(x)
}
