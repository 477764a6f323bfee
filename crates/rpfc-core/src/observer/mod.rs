//! Observers (estimators): the nonlinear disturbance observer of the paper and the
//! extended state observer of the IOL + ESO baseline, and the [`clock`] that keeps their
//! time across dropped samples.

pub mod clock;
pub mod eso;
pub mod ndo;

pub use eso::{Eso, EsoParams};
pub use ndo::{Ndo, NdoParams};
