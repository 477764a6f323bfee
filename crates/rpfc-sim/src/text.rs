//! Small text helpers shared by every layer: Markdown table cells.
//!
//! A bottom file: it imports nothing of the crate.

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
    fn markdown_cells_round_trip() {
        let row = format!("| {} | {} |", md_cell("max |offset|"), md_cell("a\nb"));
        assert_eq!(row, "| max \\|offset\\| | a b |");
        assert_eq!(md_row_cells(&row), vec!["max \\|offset\\|".to_string(), "a b".to_string()]);
        assert_eq!(md_row_cells("|---|---:|").len(), 2);
    }
}
