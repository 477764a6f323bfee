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
