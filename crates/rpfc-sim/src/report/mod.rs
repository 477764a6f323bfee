//! Reports: output files ([`output`]) in safe output directories ([`outdir`]), figures ([`plot`]), the paper's claims checked
//! from the metrics ([`claims`]), and the reproduction of the paper's Section 4
//! ([`reproduce`]) with its Markdown and HTML pages.

pub mod claims;
pub mod fly;
pub mod outdir;
pub mod output;
pub mod plot;
pub mod reproduce;
