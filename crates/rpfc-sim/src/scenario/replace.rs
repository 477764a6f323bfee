//! A scenario with some keys replaced: the same dotted keys as the TOML file
//! (`uncertainty.f1`, `noise.alpha`, `reference`), the result validated like a file.
//!
//! The scenario's validated file ([`Scenario::file`]) is turned into a TOML table, each
//! key is set (a table value replaces the whole table, so `reference = {kind = "step",
//! final = 5.0}` switches the kind; `None` removes the key, which restores its default),
//! and the table is read back as a [`ScenarioFile`] and validated by
//! [`Scenario::validate`]. Errors are the file's one-line [`ScenarioError`]s, naming the
//! key: `scenario fig4: noise.alpha = -1: expected a number in [0, 10] deg`, or
//! `scenario fig4: nosie.alpha: unknown field `nosie`, expected one of ...`.
//!
//! ```
//! use rpfc_sim::scenario::{replace::replace, Scenario};
//! let fig4 = Scenario::load("fig4").unwrap();
//! let quiet = replace(&fig4, &[("noise.alpha".into(), Some(0.0.into())), ("uncertainty.f1".into(), Some(0.2.into()))])
//!     .unwrap();
//! assert_eq!((quiet.noise.alpha, quiet.uncertainty.f1, quiet.name.as_str()), (0.0, 0.2, "fig4"));
//! let e = replace(&fig4, &[("noise.alpha".into(), Some((-1.0).into()))]).unwrap_err();
//! assert_eq!(e.to_string(), "scenario fig4: noise.alpha = -1: expected a number in [0, 10] deg");
//! ```

use crate::text::escape_controls;
use serde::Deserialize;

use super::{clip, Scenario, ScenarioError, ScenarioFile, MAX_MESSAGE_CHARS, MAX_VALUE_CHARS};

/// One replacement: a dotted key and its new value (`None`: remove the key, i.e. its
/// default).
pub type Change = (String, Option<toml::Value>);

/// `scenario` with `changes` applied in order, validated; errors name the key. The
/// scenario keeps its name unless `name` is replaced.
pub fn replace(scenario: &Scenario, changes: &[Change]) -> Result<Scenario, ScenarioError> {
    let origin = scenario.name.as_str();
    let base = match toml::Value::try_from(&scenario.file) {
        Ok(toml::Value::Table(t)) => t,
        // a validated file always serializes to a table
        _ => {
            return Err(ScenarioError::Parse {
                origin: origin.into(),
                message: "the scenario cannot be written".into(),
            })
        }
    };
    let mut table = base.clone();
    for (key, value) in changes {
        set(&mut table, key, value.as_ref(), origin)?;
    }
    let file = match read(table) {
        Ok(file) => file,
        Err(message) => {
            // name the first key whose change makes the file unreadable
            let mut partial = base;
            let mut culprit = changes.last().map(|c| c.0.as_str()).unwrap_or("");
            for (key, value) in changes {
                set(&mut partial, key, value.as_ref(), origin)?;
                if read(partial.clone()).is_err() {
                    culprit = key;
                    break;
                }
            }
            let message = clip(&message, MAX_MESSAGE_CHARS);
            // toml's message names the key itself for some fields (`ndo.gains: expected ...`)
            let message = if message.starts_with(culprit) { message } else { format!("{culprit}: {message}") };
            return Err(ScenarioError::Parse { origin: origin.into(), message });
        }
    };
    Scenario::validate(file, origin, &scenario.name)
}

/// The table as a scenario file, or toml's message (one line).
fn read(table: toml::Table) -> Result<ScenarioFile, String> {
    ScenarioFile::deserialize(toml::Value::Table(table))
        .map_err(|e| e.message().trim().lines().next().unwrap_or("").to_string())
}

fn invalid(origin: &str, key: &str, value: Option<&toml::Value>, expected: String) -> ScenarioError {
    let value = value.map_or_else(|| "(none)".to_string(), |v| v.to_string());
    ScenarioError::Invalid {
        origin: origin.into(),
        field: clip(&escape_controls(key), MAX_VALUE_CHARS),
        value: clip(&value, MAX_VALUE_CHARS),
        expected,
    }
}

/// Set (or with `None` remove) the dotted `key` in `table`; missing tables on the way
/// are created (an unknown one is then reported when the file is read).
fn set(table: &mut toml::Table, key: &str, value: Option<&toml::Value>, origin: &str) -> Result<(), ScenarioError> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(invalid(origin, key, value, "a dotted key of the scenario file, e.g. noise.alpha".into()));
    }
    let (leaf, path) = parts.split_last().expect("split yields at least one part");
    let mut t = table;
    for (i, part) in path.iter().enumerate() {
        let entry = t.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            _ => {
                let at = parts[..=i].join(".");
                return Err(invalid(
                    origin,
                    key,
                    value,
                    format!("a key of the scenario file (`{at}` is a value, not a table)"),
                ));
            }
        };
    }
    match value {
        Some(v) => {
            t.insert(leaf.to_string(), v.clone());
        }
        None => {
            t.remove(*leaf);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn change(key: &str, v: impl Into<toml::Value>) -> Change {
        (key.into(), Some(v.into()))
    }

    fn err(sc: &Scenario, changes: &[Change]) -> String {
        replace(sc, changes).unwrap_err().to_string()
    }

    #[test]
    fn replaced_keys_equal_the_same_file_edited() {
        let fig4 = Scenario::load("fig4").unwrap();
        let s = replace(
            &fig4,
            &[
                change("uncertainty.f1", 0.2),
                change("noise.alpha", 0),
                change("pfc.coincidence", toml::Value::Array(vec![5.into(), 9.into()])),
                change("duration", 4),
                ("noise.iol_eso_alpha".into(), None),
            ],
        )
        .unwrap();
        let text = Scenario::load("fig4")
            .unwrap()
            .to_toml()
            .replace("f1 = 0.3", "f1 = 0.2")
            .replace("duration = 10.0", "duration = 4.0")
            .replace("coincidence = [7, 8]", "coincidence = [5, 9]")
            .replace("iol_eso_alpha = 0.01\n", "");
        let mut edited = Scenario::from_toml(&text, "fig4", "fig4").unwrap();
        edited.file.noise.alpha = 0.0;
        let edited = Scenario::validate(edited.file, "fig4", "fig4").unwrap();
        assert_eq!(s, edited);
        assert_eq!((s.noise.alpha, s.noise.iol_eso_alpha, s.steps()), (0.0, None, 400));
        // the original is unchanged, and no change is the same scenario
        assert_eq!(fig4.uncertainty.f1, 0.3);
        assert_eq!(replace(&fig4, &[]).unwrap(), fig4);
    }

    #[test]
    fn a_table_replaces_the_whole_table() {
        let fig2 = Scenario::load("fig2").unwrap();
        let mut step = toml::Table::new();
        step.insert("kind".into(), "step".into());
        step.insert("final".into(), 5.0.into());
        step.insert("time".into(), 1.0.into());
        let s = replace(&fig2, &[change("reference", step)]).unwrap();
        assert_eq!(s.reference, crate::reference::ReferenceSignal::Step { initial: 0.0, final_value: 5.0, time: 1.0 });
        // the offset windows follow the new reference, as for a file
        assert_eq!(s.offset_windows, vec![[0.5, 0.9], [9.5, 10.0]]);
        let s = replace(&s, &[change("reference.final", -3.0), change("name", "mine")]).unwrap();
        assert_eq!((s.reference.value(2.0), s.name.as_str()), (-3.0, "mine"));
    }

    #[test]
    fn errors_name_the_key() {
        let fig4 = Scenario::load("fig4").unwrap();
        assert_eq!(
            err(&fig4, &[change("uncertainty.f1", 0.2), change("noise.alpha", -1.0)]),
            "scenario fig4: noise.alpha = -1: expected a number in [0, 10] deg"
        );
        let e = err(&fig4, &[change("noise.alpha", 0.0), change("nosie.alpha", 0.0)]);
        assert!(e.starts_with("scenario fig4: nosie.alpha: unknown field `nosie`"), "{e}");
        let e = err(&fig4, &[change("noise.alhpa", 0.0)]);
        assert!(e.starts_with("scenario fig4: noise.alhpa: unknown field `alhpa`"), "{e}");
        let e = err(&fig4, &[change("noise.alpha", "loud")]);
        assert!(e.starts_with("scenario fig4: noise.alpha: invalid type: string \"loud\""), "{e}");
        let e = err(&fig4, &[change("ndo.gains", toml::Value::Array(vec![1.into(), 2.into()]))]);
        assert!(e.starts_with("scenario fig4: ndo.gains: expected exactly 3 numbers"), "{e}");
        assert_eq!(
            err(&fig4, &[change("duration.x", 1.0)]),
            "scenario fig4: duration.x = 1.0: expected a key of the scenario file (`duration` is a value, not a table)"
        );
        assert!(err(&fig4, &[change("noise..alpha", 1.0)]).contains("expected a dotted key"));
        assert!(err(&fig4, &[change("", 1.0)]).contains("expected a dotted key"));
        // every message is one line, with control characters escaped
        let e = err(&fig4, &[change("noise.\u{1b}[2J", 1.0)]);
        assert!(!e.chars().any(char::is_control), "{e:?}");
        // removing a required key
        let e = err(&fig4, &[("reference.kind".into(), None)]);
        assert!(e.starts_with("scenario fig4: reference.kind: "), "{e}");
    }
}
