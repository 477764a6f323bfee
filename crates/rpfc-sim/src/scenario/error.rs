//! Scenario errors: one line each, naming the file, the field, the value given and what
//! is accepted; control characters escaped; TOML parse errors with line and column.

use super::*;
use crate::text::escape_controls;

/// Why a scenario could not be loaded.
///
/// Every message is one line: control characters in it (from a file name, a key or a
/// value) are escaped (`\n`, `\u{1b}`), long values are shortened, and the input text is
/// never echoed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The TOML could not be parsed into a scenario (syntax error, unknown key, wrong type).
    Parse {
        /// The file or preset.
        origin: String,
        /// Where (`line L, column C: `, when known) and the parser's message, one line.
        message: String,
    },
    /// A field has a value outside its accepted range.
    Invalid {
        /// The file or preset.
        origin: String,
        /// The field, as in the file (e.g. `noise.alpha`).
        field: String,
        /// The value given.
        value: String,
        /// What is accepted.
        expected: String,
    },
    /// Neither a preset nor a readable file.
    Unknown {
        /// What was asked for.
        name: String,
        /// The preset names.
        available: String,
    },
    /// The file exists but could not be read.
    Io {
        /// The path.
        path: String,
        /// The OS error.
        message: String,
    },
    /// The file is larger than [`MAX_FILE_BYTES`]; it was not read.
    TooLarge {
        /// The path.
        origin: String,
        /// Its size in bytes (from its metadata), or how much was read of it.
        bytes: u64,
        /// `bytes` is a lower bound: the file grew, or has no known size.
        at_least: bool,
    },
    /// The name given is both a preset and a file in the current directory.
    Ambiguous {
        /// What was asked for.
        name: String,
    },
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let line = match self {
            Self::Parse { origin, message } => format!("scenario {origin}: {message}"),
            Self::Invalid { origin, field, value, expected } => {
                format!("scenario {origin}: {field} = {value}: expected {expected}")
            }
            Self::Unknown { name, available } => {
                format!("unknown scenario '{name}': not a preset (available: {available}) and no such file")
            }
            Self::Io { path, message } => format!("cannot read scenario file {path}: {message}"),
            Self::TooLarge { origin, bytes, at_least } => format!(
                "scenario {origin}: file is {}{bytes} bytes: expected at most {} MiB",
                if *at_least { "at least " } else { "" },
                MAX_FILE_BYTES >> 20
            ),
            Self::Ambiguous { name } => format!(
                "'{name}' is both a preset and a file in this directory: write ./{name} for the file, or rename it"
            ),
        };
        f.write_str(&crate::text::escape_controls(&line))
    }
}

/// At most `max` characters of `s`, with `...` when shortened.
pub(super) fn clip(s: &str, max: usize) -> String {
    match s.char_indices().nth(max) {
        Some((i, _)) => format!("{}...", &s[..i]),
        None => s.to_string(),
    }
}

/// A number as written in messages: plain for magnitudes in [1e-4, 1e5), else in
/// exponent form (`1e308`, not 309 digits).
pub(super) fn num(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() || a == 0.0 || (1e-4..1e5).contains(&a) {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}

/// 1-based line and column (in characters) of byte offset `at` of `text`.
pub(super) fn line_column(text: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (before.bytes().filter(|&b| b == b'\n').count() + 1, before[line_start..].chars().count() + 1)
}

/// The parser's error as one line: where, then toml's message without its excerpt of the
/// input (`toml::de::Error`'s `Display` quotes the whole offending line).
pub(super) fn parse_error(text: &str, origin: &str, e: &toml::de::Error) -> ScenarioError {
    // toml's message is one line; a line break in it comes from the input (a key or a
    // string) and is escaped by `Display`
    let message = clip(&plain_types(e.message().trim()), MAX_MESSAGE_CHARS);
    let message = match e.span() {
        Some(span) => {
            let (line, column) = line_column(text, span.start);
            if let Some(said) = field_at(text, span.start).and_then(|f| malformed_value(text, span.start, &f, &message))
            {
                return ScenarioError::Parse {
                    origin: origin.to_string(),
                    message: format!("line {line}, column {column}: {said}"),
                };
            }
            match field_at(text, span.start) {
                // a value of the wrong type: name the field (unless the message does)
                Some(field) if message.starts_with("invalid") && !message.contains(&field) => {
                    format!("line {line}, column {column}: {field}: {message}")
                }
                _ => format!("line {line}, column {column}: {message}"),
            }
        }
        None => message,
    };
    ScenarioError::Parse { origin: origin.to_string(), message }
}

/// What a malformed value (a syntax error inside `key = value`) was expected to be, in
/// words: `pfc.rise_time: `0.3.1` is not a number (expected a number such as 0.3, 2,
/// -1.5 or 1e-3)`. `None` when the parser's message is not about the value's spelling.
fn malformed_value(text: &str, offset: usize, field: &str, message: &str) -> Option<String> {
    let offset = offset.min(text.len());
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let value = line.split_once('=')?.1;
    // the value up to a comment (a malformed number holds no `#`)
    let value = value.split('#').next().unwrap_or("").trim();
    const NUMBER: &str = "expected a number such as 0.3, 2, -1.5 or 1e-3";
    let number_syntax = [
        "invalid float",
        "invalid exponent",
        "invalid fraction",
        "invalid mantissa",
        "invalid hexadecimal",
        "invalid octal",
        "invalid binary",
        "invalid integer",
        "`_` may only go between digits",
        "unexpected leading zero",
    ];
    let shown = clip(&escape_controls(value), MAX_VALUE_CHARS);
    if value.is_empty() {
        return Some(format!(
            "{field}: no value after `=` (expected a number, a string in quotes, true or false, or an array)"
        ));
    }
    if number_syntax.iter().any(|p| message.starts_with(p)) {
        return Some(format!("{field}: `{shown}` is not a number ({NUMBER})"));
    }
    if message.starts_with("invalid boolean") || message.starts_with("string values must be quoted") {
        let numberish = value.starts_with(|c: char| c.is_ascii_digit() || matches!(c, '+' | '-' | '.'));
        return Some(if numberish {
            format!("{field}: `{shown}` is not a number ({NUMBER}; units are not written, a string goes in quotes)")
        } else {
            format!("{field}: `{shown}` is not a value (expected a number, true or false, or a string in quotes: \"{shown}\")")
        });
    }
    None
}

/// serde's Rust type names in words (`expected f64` -> `expected a number`).
pub(super) fn plain_types(message: &str) -> String {
    let mut m = message.to_string();
    for (rust, words) in [
        ("expected f64", "expected a number"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected u32", "expected a whole number >= 0"),
        ("expected u16", "expected a whole number >= 0"),
        ("expected a boolean", "expected true or false"),
    ] {
        m = m.replace(rust, words);
    }
    // `expected struct Noise` and the like: a table
    if let Some(i) = m.find("expected struct ") {
        let end = m[i + 16..].find(|c: char| !c.is_alphanumeric()).map_or(m.len(), |j| i + 16 + j);
        m.replace_range(i..end, "expected a table");
    }
    m
}

/// The dotted key (`noise.alpha`) whose value holds byte `offset` of `text`: the key of
/// that line's `key = value`, under the last `[table]` header above it.
pub(super) fn field_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let key = line.split_once('=').map(|(k, _)| k.trim().trim_matches('"').to_string())?;
    if key.is_empty() || key.starts_with('[') || key.starts_with('#') || offset < start + line.find('=')? {
        return None;
    }
    let table = text[..start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && !l.starts_with("[["))
        .map(|l| l.trim_start_matches('[').split(']').next().unwrap_or("").trim().to_string());
    let dotted = match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key,
    };
    Some(escape_controls(&dotted).into_owned())
}

/// Longest parser message kept in an error (characters).
pub(super) const MAX_MESSAGE_CHARS: usize = 400;

/// Longest value kept in an error (characters).
pub(super) const MAX_VALUE_CHARS: usize = 120;
