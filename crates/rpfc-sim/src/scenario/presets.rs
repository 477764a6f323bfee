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
    ("climb", include_str!("../../../../scenarios/climb.toml")),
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

/// A preset's TOML as a starting point for a file of one's own (`rpfc scenarios show`):
/// the preset's text with its `name` and `description` lines commented out, so that a
/// copy saved as `my.toml` and edited is reported as `my`, not as the preset it came
/// from (a copy that keeps the preset's label would pass for the paper's figure).
pub fn copy_text(name: &str) -> Option<String> {
    let text = get(name)?;
    let mut out = format!(
        "# A copy of the rpfc preset '{name}'. Saved as my.toml it is named \"my\"; uncomment or\n# set `name` and `description` to label it yourself.\n"
    );
    for line in text.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        if key == "name" || key == "description" {
            out.push_str("# ");
        }
        out.push_str(line);
        out.push('\n');
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn a_copy_is_the_preset_but_for_its_label() {
        for name in names() {
            let copy = copy_text(name).unwrap();
            let a = Scenario::load(name).unwrap();
            let b = Scenario::from_toml(&copy, "my.toml", "my").unwrap();
            assert_eq!(b.name, "my");
            assert_eq!(b.description, "");
            let mut file = b.file.clone();
            file.name = a.file.name.clone();
            file.description = a.file.description.clone();
            assert_eq!(file, a.file, "{name}: only the label differs");
        }
    }
}
