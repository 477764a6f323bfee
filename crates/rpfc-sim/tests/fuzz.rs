//! Fuzzing, proptest-driven, in the test suite (the libFuzzer targets in `fuzz/` check
//! the same invariants, `support/fuzz_checks.rs`, for long runs). Two targets:
//!
//! * `scenario_text`: arbitrary scenario text (presets mutated byte by byte, and small
//!   scenarios with hostile values, and values inside and at the bounds of each key's
//!   accepted range, in many fields) through parsing, validation and, when
//!   accepted, a short simulation with every controller. Nothing may panic; an accepted
//!   scenario's run records only finite numbers and commands within the soft limit.
//! * `controller_inputs`: every core controller's `update` with arbitrary f64 times,
//!   measurements and reference values (NaN, ±Inf, huge, subnormal): the command is
//!   always finite and within the soft limit.
//!
//! `RPFC_FUZZ_CASES=N` scales both (default: a quick run for the test suite).

#[path = "support/fuzz_checks.rs"]
mod fuzz_checks;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use rpfc_sim::scenario::{presets, Scenario};

fn cases(default: u32) -> u32 {
    std::env::var("RPFC_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn hostile_number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0.0".to_string()),
        Just("-0.0".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("5e-324".to_string()),
        Just("-1.0".to_string()),
        Just("9223372036854775807".to_string()),
        Just("\"text\"".to_string()),
        Just("[1.0, 2.0]".to_string()),
        Just("true".to_string()),
        (-1e6..1e6f64).prop_map(|v| format!("{v:?}")),
        (-2.0..2.0f64).prop_map(|v| format!("{v:?}")),
    ]
}

/// `(table, key, lo, hi, integer)`: the keys the hostile scenarios set, with the range
/// validation accepts (`docs/scenario-format.md`), so that values at and inside the bounds
/// are flown too: an accepted scenario must still record only finite numbers.
const KEYS: &[(&str, &str, f64, f64, bool)] = &[
    ("", "duration", 0.01, 3600.0, false),
    ("", "control_period", 1e-4, 1.0, false),
    ("", "integration_step", 1e-8, 1.0, false),
    ("", "seed", 0.0, 1e6, true),
    ("uncertainty", "f1", -1.0, 10.0, false),
    ("uncertainty", "tau", -1.0, 10.0, false),
    ("disturbance", "d1", -1000.0, 1000.0, false),
    ("disturbance", "d2", -10000.0, 10000.0, false),
    ("noise", "alpha", 0.0, 10.0, false),
    ("noise", "q", 0.0, 10.0, false),
    ("noise", "iol_eso_alpha", 0.0, 10.0, false),
    ("servo", "position_limit", 0.0, 90.0, false),
    ("servo", "rate_limit", 0.0, 1e5, false),
    ("servo", "command_limit", 0.0, 90.0, false),
    ("pfc", "rise_time", 0.0, 100.0, false),
    ("pfc", "base_functions", 1.0, 3.0, true),
    ("pfc", "coincidence", 1.0, 200.0, true),
    ("ndo", "gains", 0.0, 1e4, false),
    ("sdre", "r", 0.0, 1e12, false),
    ("sdre", "q", 0.0, 1e12, false),
    ("iol_eso", "control_bandwidth", 0.0, 1e4, false),
    ("iol_eso", "observer_bandwidth", 0.0, 1e4, false),
    ("iol_eso", "prefilter_bandwidth", 0.0, 1e4, false),
    ("airframe", "tau", 0.0, 1e9, false),
    ("airframe", "v", 0.0, 1e4, false),
    ("airframe", "rho", 0.0, 10.0, false),
    ("airframe", "mach", 0.0, 20.0, false),
    ("airframe", "c_m", -1e6, 1e6, false),
    ("metrics", "recovery_from", 0.0, 10.0, false),
    ("reference", "value", -90.0, 90.0, false),
];

/// A value for key `k`: hostile, or inside or at the bounds of its accepted range.
fn value_for(k: usize) -> impl Strategy<Value = String> {
    let (_, _, lo, hi, integer) = KEYS[k];
    let fmt = move |v: f64| if integer { format!("{}", v.round() as i64) } else { format!("{v:?}") };
    prop_oneof![
        2 => hostile_number(),
        2 => (lo..=hi).prop_map(fmt),
        1 => prop_oneof![Just(lo), Just(hi)].prop_map(fmt),
    ]
}

/// Parse, validate and (when accepted) fly a short piece of the scenario with every
/// controller. Returns whether it was accepted.
fn exercise(text: &str) -> Result<bool, TestCaseError> {
    let sc = match Scenario::from_toml(text, "fuzz", "fuzz") {
        Ok(sc) => sc,
        Err(e) => {
            if std::env::var("RPFC_FUZZ_DEBUG").is_ok() {
                eprintln!("---\n{text}\n=> {e}");
            }
            return Ok(false);
        }
    };
    // a short piece: at most 30 control periods
    fuzz_checks::fly_short(sc, 30.0).map_err(TestCaseError::fail)?;
    Ok(true)
}

/// Fly `n` scenario texts drawn from `texts` through [`exercise`]; some (`what`) must be
/// valid, else the simulation part is never fuzzed.
fn fly_texts(n: u32, texts: impl Strategy<Value = String>, what: &str) {
    let mut runner = TestRunner::new(Config { cases: n, failure_persistence: None, ..Config::default() });
    let accepted = std::cell::Cell::new(0u32);
    runner
        .run(&texts, |text| {
            if exercise(&text)? {
                accepted.set(accepted.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    eprintln!("scenario_text: {n} {what}, {} accepted and flown", accepted.get());
    assert!(accepted.get() > 0, "some {what} must stay valid (else the simulation part is never fuzzed)");
}

#[test]
fn scenario_text() {
    let n = cases(300);
    // mutated presets
    let presets: Vec<&'static str> = presets::PRESETS.iter().map(|(_, t)| *t).collect();
    let mutated =
        (0..presets.len(), proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0..3u8), 1..6))
            .prop_map(move |(i, edits)| {
                let mut bytes = presets[i].as_bytes().to_vec();
                for (at, b, op) in edits {
                    let pos = at.index(bytes.len().max(1));
                    match op {
                        0 if pos < bytes.len() => bytes[pos] = b,
                        1 => bytes.insert(pos.min(bytes.len()), b),
                        _ if pos < bytes.len() => {
                            bytes.remove(pos);
                        }
                        _ => {}
                    }
                }
                String::from_utf8_lossy(&bytes).into_owned()
            });
    fly_texts(n, mutated, "mutated presets");
    // hostile values in small scenarios
    let key_value = (0..KEYS.len()).prop_flat_map(|k| (Just(k), value_for(k)));
    let hostile = proptest::collection::vec(key_value, 1..4).prop_map(|kv| {
        let mut tables: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
        for (k, v) in kv {
            let (table, key, ..) = KEYS[k];
            let v = if key == "gains" || key == "q" && table == "sdre" {
                format!("[{v}, 30.0, 40.0]")
            } else if key == "coincidence" {
                format!("[{v}]")
            } else {
                v
            };
            tables.entry(table).or_default().push(format!("{key} = {v}"));
        }
        let mut text = String::from("duration = 0.3\n");
        if let Some(top) = tables.remove("") {
            text = top.join("\n") + "\n";
        }
        for (t, lines) in tables {
            if t == "reference" {
                text.push_str("[reference]\nkind = \"constant\"\n");
            } else {
                text.push_str(&format!("[{t}]\n"));
            }
            text.push_str(&(lines.join("\n") + "\n"));
        }
        text
    });
    fly_texts(n, hostile, "hostile scenarios");
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => proptest::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::MAX),
        1 => Just(f64::MIN_POSITIVE / 2.0),
        4 => -100.0..100.0f64,
    ]
}

#[test]
fn controller_inputs() {
    let n = cases(3000);
    let mut runner = TestRunner::new(Config { cases: n, failure_persistence: None, ..Config::default() });
    let strategy = proptest::collection::vec((any_f64(), any_f64(), any_f64(), any_f64(), any_f64()), 1..12);
    runner
        .run(&strategy, |steps| {
            for mut c in fuzz_checks::core_controllers() {
                fuzz_checks::drive(c.as_mut(), &steps).map_err(TestCaseError::fail)?;
            }
            Ok(())
        })
        .unwrap();
    eprintln!("controller_inputs: {n} sequences of up to 11 steps x 5 controllers");
}
