//! The built-in presets: the files of `scenarios/`, compiled in (one source).

/// `(name, TOML text)` of every preset.
pub const PRESETS: &[(&str, &str)] = &[
    ("nominal", include_str!("../../../../scenarios/nominal.toml")),
    ("fig2", include_str!("../../../../scenarios/fig2.toml")),
    ("fig3", include_str!("../../../../scenarios/fig3.toml")),
    ("fig4", include_str!("../../../../scenarios/fig4.toml")),
    ("fig5", include_str!("../../../../scenarios/fig5.toml")),
    ("fig6", include_str!("../../../../scenarios/fig6.toml")),
    ("fig7", include_str!("../../../../scenarios/fig7.toml")),
];

/// The TOML text of a preset.
pub fn get(name: &str) -> Option<&'static str> {
    PRESETS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The preset names, in order.
pub fn names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

/// The paper's figure presets, `fig2` ... `fig7`.
pub const PAPER_FIGURES: [&str; 6] = ["fig2", "fig3", "fig4", "fig5", "fig6", "fig7"];
