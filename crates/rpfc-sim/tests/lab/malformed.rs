//! Every file in tests/malformed/ is a scenario that must be rejected; its first line,
//! `# expect: <fragment>`, gives a fragment the error message must contain (the field,
//! the value and what is accepted).

use rpfc_sim::scenario::Scenario;

#[test]
fn malformed_scenarios_are_rejected_with_the_expected_message() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 30, "at least 30 malformed files, found {}", files.len());
    let mut failures = Vec::new();
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{} lacks its '# expect: ' line", path.display()));
        match Scenario::load(path.to_str().unwrap()) {
            Ok(_) => failures.push(format!("{}: accepted", path.display())),
            Err(e) => {
                let msg = e.to_string();
                if !msg.contains(expect) {
                    failures.push(format!("{}: expected '{expect}' in:\n{msg}", path.display()));
                }
                // every message names where it came from
                if !msg.contains(path.to_str().unwrap()) {
                    failures.push(format!("{}: message does not name the file:\n{msg}", path.display()));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
