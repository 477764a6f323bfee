//! Small text helpers shared by every layer: Markdown table cells, one escape for
//! terminal control and bidirectional characters, and one bound on how much of a user's
//! input a message quotes (200 characters).
//!
//! A bottom file: it imports nothing of the crate.

use std::borrow::Cow;

/// The most characters of user input one message quotes ([`quoted`]).
pub const MAX_QUOTED: usize = 200;

/// Whether `c` can change what a terminal shows beyond its own glyph: a control
/// character (`\n`, ESC, ...), a Unicode bidirectional control (U+061C, U+200E, U+200F,
/// U+202A to U+202E, U+2066 to U+2069, which reverse the text after them), a line or
/// paragraph separator, or an invisible format character (zero-width space and joiners,
/// word joiner, the byte-order mark).
pub fn is_hazard(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{061C}' | '\u{200B}'..='\u{200F}' | '\u{2028}'..='\u{202E}' | '\u{2060}'..='\u{2069}' | '\u{FEFF}')
}

/// `s` with every [`is_hazard`] character escaped (`\n`, `\u{1b}`, `\u{202e}`): no text
/// rpfc prints can move the cursor, change colours, start a line or reverse the text.
pub fn escape_controls(s: &str) -> Cow<'_, str> {
    if !s.chars().any(is_hazard) {
        return Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else if is_hazard(c) {
            out.extend(c.escape_unicode());
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

/// At most `max` characters of `s`, with `...` when shortened.
pub fn clip(s: &str, max: usize) -> Cow<'_, str> {
    match s.char_indices().nth(max) {
        Some((i, _)) => Cow::Owned(format!("{}... ({} characters)", &s[..i], s.chars().count())),
        None => Cow::Borrowed(s),
    }
}

/// User input as a message quotes it: escaped, at most [`MAX_QUOTED`] characters.
pub fn quoted(s: &str) -> String {
    escape_controls(&clip(s, MAX_QUOTED)).into_owned()
}

/// A whole message bounded for one line of a terminal or a log (every quoted input in
/// it is already clipped; this caps what several of them add up to).
pub fn bounded_message(s: &str) -> String {
    clip(&escape_controls(s), 8 * MAX_QUOTED).into_owned()
}

/// Text for one cell of a Markdown table: `|` escaped (`\|`), line breaks and other
/// control characters as spaces, so a cell never splits a row.
pub fn md_cell(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '|' => "\\|".to_string(),
            c if c.is_control() => " ".to_string(),
            c => c.to_string(),
        })
        .collect()
}

/// The cells of a Markdown table row (`| a | b \| c |` -> `["a", "b \| c"]`): split at
/// the `|` that are not escaped. For tests and readers of rpfc's own tables.
pub fn md_row_cells(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|');
    let inner = inner.strip_suffix('|').filter(|r| !r.ends_with('\\')).unwrap_or(inner);
    let mut cells = vec![String::new()];
    let mut escaped = false;
    for c in inner.chars() {
        if c == '|' && !escaped {
            cells.push(String::new());
        } else if let Some(last) = cells.last_mut() {
            last.push(c);
        }
        escaped = c == '\\' && !escaped;
    }
    cells.into_iter().map(|c| c.trim().to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_clips() {
        assert_eq!(escape_controls("a\u{1b}[2Jb\n"), "a\\u{1b}[2Jb\\n");
        assert_eq!(escape_controls("evil\u{202e}txt"), "evil\\u{202e}txt");
        assert!(matches!(escape_controls("plain é"), Cow::Borrowed(_)));
        let long = "x".repeat(100_000);
        let q = quoted(&long);
        assert!(q.len() < 260 && q.ends_with("(100000 characters)"), "{q}");
        assert_eq!(quoted("short"), "short");
    }

    #[test]
    fn markdown_cells_round_trip() {
        let row = format!("| {} | {} |", md_cell("max |offset|"), md_cell("a\nb"));
        assert_eq!(row, "| max \\|offset\\| | a b |");
        assert_eq!(md_row_cells(&row), vec!["max \\|offset\\|".to_string(), "a b".to_string()]);
        assert_eq!(md_row_cells("|---|---:|").len(), 2);
    }
}

/// A bad value of a setting, on one line: `field = value: expected ...`.
///
/// `field` is the library's name of the setting (a job's field, which is also the Python
/// package's argument: `samples`, `max_evaluations`, `require_gm`), never a front end's
/// flag: the CLI renames it to its flag (`--samples`) before it prints the error
/// ([`BadValue::rename_field`]), so that each front end speaks its own words.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field} = {value}: expected {expected}")]
pub struct BadValue {
    /// The setting.
    pub field: String,
    /// The value given (quoted, bounded, escaped by the caller when it is user text).
    pub value: String,
    /// What is accepted.
    pub expected: String,
}

impl BadValue {
    /// A bad `value` of `field`.
    pub fn new(field: &str, value: impl std::fmt::Display, expected: impl Into<String>) -> Self {
        Self { field: field.into(), value: value.to_string(), expected: expected.into() }
    }

    /// Rename the field as a front end calls it (`name` returns `None` to keep it).
    pub fn rename_field(&mut self, name: &dyn Fn(&str) -> Option<String>) {
        if let Some(n) = name(&self.field) {
            self.field = n;
        }
    }
}
