//! The documentation keeps its promises.
//!
//! * `README.md` stays a front page: at most 12 000 bytes.
//! * No link of `README.md`, `docs/*.md` or `crates/rpfc-py/README.md` points outside the
//!   repository, every relative link resolves to a file that exists (and its `#anchor` to
//!   a heading there), no text points at a path outside the repository, and every
//!   Markdown table has as many cells in each row as in its header.
//! * Every number the docs quote from a run (the results, robustness, latency, climb and
//!   margins tables, and the numbers in the findings) equals what the command named next
//!   to it gives now, within the printed precision: the docs cannot go stale. The
//!   commands are the fast ones (`compare`, `margins` at single points, one corner sweep,
//!   `flight-condition`), run through the real binary; `reproduce` is not needed, since it
//!   flies the same scenarios.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use super::support::json;
use serde_json::Value;

// ---------------------------------------------------------------------------------------
// The files

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// What a user reads: the README, docs/, the Python manual.
fn user_docs() -> Vec<PathBuf> {
    let root = root();
    let mut out = vec![root.join("README.md"), root.join("crates/rpfc-py/README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    out.extend(docs);
    out
}

/// The lines outside fenced code blocks.
fn prose_lines(md: &str) -> Vec<&str> {
    let mut fenced = false;
    let mut out = Vec::new();
    for line in md.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            out.push(line);
        }
    }
    out
}

/// The text outside code blocks with every run of whitespace made one space, so a quoted
/// phrase is found whatever the line breaks.
fn flat(md: &str) -> String {
    prose_lines(md).join(" ").split_whitespace().collect::<Vec<_>>().join(" ")
}

// ---------------------------------------------------------------------------------------
// Markdown: links, anchors, tables

/// `(target, line number)` of every inline link and image `[..](target)` outside code.
fn links(md: &str) -> Vec<(String, usize)> {
    let mut out = Vec::new();
    for (i, line) in prose_lines(md).into_iter().enumerate() {
        let mut rest = line;
        while let Some(p) = rest.find("](") {
            let after = &rest[p + 2..];
            let Some(end) = after.find(')') else { break };
            out.push((after[..end].trim().to_string(), i + 1));
            rest = &after[end..];
        }
    }
    out
}

/// GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

fn anchors(md: &str) -> BTreeSet<String> {
    prose_lines(md).into_iter().filter(|l| l.starts_with('#')).map(|l| slug(l.trim_start_matches('#'))).collect()
}

/// A Markdown table: its header cells and rows of cells.
#[derive(Debug)]
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

/// The cells of a table line, split at unescaped `|`.
fn cells(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|');
    let inner = inner.strip_suffix('|').unwrap_or(inner);
    let mut out = vec![String::new()];
    let mut chars = inner.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => {
                out.last_mut().unwrap().push('|');
                chars.next();
            }
            '|' => out.push(String::new()),
            c => out.last_mut().unwrap().push(c),
        }
    }
    out.into_iter().map(|c| c.trim().to_string()).collect()
}

fn tables(md: &str) -> Vec<Table> {
    let lines = prose_lines(md);
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let is_row = |l: &str| l.trim_start().starts_with('|');
        if is_row(lines[i]) && i + 1 < lines.len() && lines[i + 1].trim_start().starts_with("|-") {
            let header = cells(lines[i]);
            let mut rows = Vec::new();
            let mut j = i + 2;
            while j < lines.len() && is_row(lines[j]) {
                rows.push(cells(lines[j]));
                j += 1;
            }
            out.push(Table { header, rows });
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// The table whose header starts with `first` cells.
fn table(md: &str, first: &[&str]) -> Table {
    tables(md)
        .into_iter()
        .find(|t| t.header.len() >= first.len() && t.header.iter().zip(first).all(|(h, f)| h == f))
        .unwrap_or_else(|| panic!("no table with header {first:?}"))
}

/// The table of `md` whose header starts with `first`, which must have `rows` rows (a
/// table that lost or gained a row no longer matches what this file checks).
fn table_of(md: &str, first: &[&str], rows: usize) -> Table {
    let t = table(md, first);
    assert_eq!(
        t.rows.len(),
        rows,
        "the table {first:?} has {} rows: update crates/rpfc/tests/commands/docs.rs",
        t.rows.len()
    );
    t
}

// ---------------------------------------------------------------------------------------
// Numbers as printed

/// A number as the docs print it: its value and the half-unit of its last digit.
#[derive(Debug, Clone, Copy)]
struct Num {
    value: f64,
    tol: f64,
}

/// The numbers in `s`, in order (a `-` is a sign only when it does not follow a digit).
fn numbers(s: &str) -> Vec<Num> {
    let b: Vec<char> = s.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || (b[i] == '-'
                && b.get(i + 1).is_some_and(|c| c.is_ascii_digit())
                && (i == 0 || !(b[i - 1].is_ascii_digit() || b[i - 1].is_alphabetic())));
        if !starts || (i > 0 && (b[i - 1].is_alphabetic() || b[i - 1] == '_' || b[i - 1] == '.')) {
            i += 1;
            continue;
        }
        let start = i;
        if b[i] == '-' {
            i += 1;
        }
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        let mut decimals = 0i32;
        if i + 1 < b.len() && b[i] == '.' && b[i + 1].is_ascii_digit() {
            i += 1;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
                decimals += 1;
            }
        }
        let mut exp = 0i32;
        if i + 1 < b.len() && b[i] == 'e' && (b[i + 1].is_ascii_digit() || b[i + 1] == '-') {
            let e0 = i + 1;
            i += 2;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            exp = b[e0..i].iter().collect::<String>().parse().unwrap();
        }
        let text: String = b[start..i].iter().collect();
        let value: f64 = text.parse().unwrap();
        out.push(Num { value, tol: 0.5 * 10f64.powi(exp - decimals) });
    }
    out
}

/// The one number of a table cell, `None` for an absent value (`-`).
fn cell_num(cell: &str) -> Option<Num> {
    let c = cell.trim().trim_start_matches('±');
    if c == "-" {
        return None;
    }
    let n = numbers(c);
    assert!(!n.is_empty(), "no number in the cell {cell:?}");
    Some(n[0])
}

/// Whether `doc` is `actual` as printed (rounded to its digits).
fn agrees(doc: Num, actual: f64) -> bool {
    (doc.value - actual).abs() <= doc.tol * (1.0 + 1e-9) + 1e-12 * actual.abs()
}

fn check(what: &str, doc: Option<Num>, actual: Option<f64>) {
    match (doc, actual) {
        (None, None) => {}
        (Some(d), Some(a)) => assert!(agrees(d, a), "{what}: the docs say {}, the command gives {a}", d.value),
        (d, a) => panic!("{what}: the docs say {:?}, the command gives {a:?}", d.map(|d| d.value)),
    }
}

/// The first `n` numbers after the phrase `before` in the flattened text.
fn after(text: &str, before: &str, n: usize) -> Vec<Num> {
    let at = text
        .find(before)
        .unwrap_or_else(|| panic!("the docs no longer say {before:?}: update crates/rpfc/tests/commands/docs.rs"));
    let found = numbers(&text[at + before.len()..]);
    assert!(found.len() >= n, "fewer than {n} numbers after {before:?}");
    found[..n].to_vec()
}

/// The number right after `before` agrees with `actual`.
fn says(text: &str, before: &str, actual: f64) {
    check(before, Some(after(text, before, 1)[0]), Some(actual));
}

// ---------------------------------------------------------------------------------------
// The commands

fn rpfc(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_rpfc")).args(args).output().unwrap();
    assert!(o.status.success(), "rpfc {}: {}\n{}", args.join(" "), o.status, String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn f(v: &Value) -> Option<f64> {
    v.as_f64()
}

/// `rpfc compare -s <scenario> [extra] --out <tmp>`: each controller's metrics.json.
fn compare(tmp: &Path, name: &str, scenario: &str, extra: &[&str]) -> BTreeMap<String, Value> {
    let out = tmp.join(name);
    let mut args = vec!["compare", "-s", scenario];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    rpfc(&args);
    let all = json(&out.join("summary.json"));
    all.as_array().unwrap().iter().map(|m| (m["controller"].as_str().unwrap().to_string(), m.clone())).collect()
}

/// A preset's TOML (as `rpfc scenarios show` prints it) changed by `edits` (first
/// occurrence replaced) and `extra` appended, written to `<tmp>/<name>.toml`.
fn scenario_file(tmp: &Path, preset: &str, name: &str, edits: &[(&str, &str)], extra: &str) -> String {
    let mut text = rpfc(&["scenarios", "show", preset]);
    for (from, to) in edits {
        assert!(text.contains(from), "{preset} has no {from:?}");
        text = text.replacen(from, to, 1);
    }
    text.push_str(extra);
    let path = tmp.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// `text` (a scenario) without the tables whose header starts with one of `tables`.
fn drop_tables(text: &str, tables: &[&str]) -> String {
    let mut out = String::new();
    let mut skip = false;
    for line in text.lines() {
        let l = line.trim();
        if l.starts_with('[') {
            skip = tables.iter().any(|t| l.starts_with(t));
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// The rows of a CSV file, each a map from column to cell.
fn csv_rows(path: &Path) -> Vec<BTreeMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let head = r.headers().unwrap().clone();
    r.records()
        .map(|rec| head.iter().zip(rec.unwrap().iter()).map(|(h, v)| (h.to_string(), v.to_string())).collect())
        .collect()
}

/// The docs' label of a controller.
fn kind_of(label: &str) -> &'static str {
    match label {
        "PFC" | "pfc" => "pfc",
        "PFC + NDO" | "pfc-ndo" => "pfc-ndo",
        "SDRE" | "sdre" => "sdre",
        "IOL + ESO" | "iol-eso" => "iol-eso",
        other => panic!("unknown controller label {other:?}"),
    }
}

const KINDS: [&str; 4] = ["pfc", "pfc-ndo", "sdre", "iol-eso"];

// ---------------------------------------------------------------------------------------
// The tests

#[test]
fn readme_is_a_front_page() {
    let n = std::fs::metadata(root().join("README.md")).unwrap().len();
    assert!(n <= 12_000, "README.md is {n} bytes: at most 12 000 (move the detail into docs/)");
    let readme = read("README.md");
    let first: Vec<&str> = readme.lines().take(6).collect();
    for cmd in ["cargo run --release -p rpfc -- reproduce", "cargo test --workspace"] {
        assert!(first.iter().any(|l| l.starts_with(cmd)), "the README's first lines give `{cmd}`");
    }
    // the quick tier leaves the slow one to CI: CI must run every test
    let ci = read(".ci/run");
    assert!(
        ci.lines().any(|l| l.trim() == "cargo test --workspace -- --include-ignored"),
        ".ci/run runs the whole suite, the slow tier included"
    );
}

#[test]
fn every_link_stays_inside_the_repository_and_resolves() {
    let root = root();
    for file in user_docs() {
        let md = std::fs::read_to_string(&file).unwrap();
        let name = file.strip_prefix(&root).unwrap().display().to_string();
        for needle in ["../shared", "/work/", "PAPER-NOTES.md"] {
            assert!(!md.contains(needle), "{name} points outside the repository ({needle:?})");
        }
        for (target, line) in links(&md) {
            if target.starts_with("http://") || target.starts_with("https://") {
                continue;
            }
            assert!(
                !target.contains("://") && !target.starts_with('/'),
                "{name}:{line}: {target} is not a relative path"
            );
            let (path, anchor) = match target.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (target.as_str(), None),
            };
            let resolved = if path.is_empty() { file.clone() } else { file.parent().unwrap().join(path) };
            let resolved = resolved.canonicalize().unwrap_or_else(|_| panic!("{name}:{line}: {target} does not exist"));
            assert!(resolved.starts_with(&root), "{name}:{line}: {target} is outside the repository");
            if let Some(anchor) = anchor {
                let text = std::fs::read_to_string(&resolved).unwrap();
                assert!(
                    anchors(&text).contains(anchor),
                    "{name}:{line}: no heading #{anchor} in {}",
                    resolved.display()
                );
            }
        }
    }
}

/// The inline code spans of `md` (outside fenced blocks).
fn code_spans(md: &str) -> Vec<String> {
    prose_lines(md)
        .iter()
        .flat_map(|l| l.split('`').skip(1).step_by(2).map(str::to_string).collect::<Vec<_>>())
        .collect()
}

/// Every repository path and every `rpfc_core::` / `rpfc_sim::` module the docs name in
/// code exists: when a file or module moves, the docs must follow.
#[test]
fn every_path_and_module_named_exists() {
    let root = root();
    let prefixes = ["crates/", "docs/", "examples/", "scripts/", "scenarios/", "fuzz/", ".ci/"];
    for file in user_docs() {
        let md = std::fs::read_to_string(&file).unwrap();
        let name = file.strip_prefix(&root).unwrap().display().to_string();
        for span in code_spans(&md) {
            for token in span.split_whitespace() {
                let token = token.trim_matches(|c: char| matches!(c, ',' | ';' | ':' | '(' | ')' | '"' | '\''));
                if prefixes.iter().any(|p| token.starts_with(p)) && !token.contains(['*', '<', '{', '$']) {
                    assert!(root.join(token).exists(), "{name}: `{token}` does not exist");
                }
                for (krate, dir) in [("rpfc_core::", "crates/rpfc-core/src"), ("rpfc_sim::", "crates/rpfc-sim/src")] {
                    let Some(path) = token.strip_prefix(krate) else { continue };
                    let mut at = root.join(dir);
                    for seg in path.split("::").filter(|s| s.starts_with(|c: char| c.is_ascii_lowercase())) {
                        let (file_rs, folder) = (at.join(format!("{seg}.rs")), at.join(seg));
                        assert!(
                            file_rs.exists() || folder.is_dir(),
                            "{name}: `{token}`: no module {seg} in {}",
                            at.display()
                        );
                        at = folder;
                    }
                }
            }
        }
    }
}

#[test]
fn every_table_is_well_formed() {
    for file in user_docs() {
        let md = std::fs::read_to_string(&file).unwrap();
        for t in tables(&md) {
            for row in &t.rows {
                assert_eq!(row.len(), t.header.len(), "{}: row {row:?} of the table {:?}", file.display(), t.header);
            }
        }
    }
}

/// results.md: the claims table and the findings from `compare` on the presets.
#[test]
fn results_and_findings_are_the_commands() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let doc = read("docs/results.md");
    let mut runs = BTreeMap::new();
    for p in ["fig2", "fig3", "fig4", "fig5", "fig6", "fig7"] {
        runs.insert(p, compare(t, p, p, &[]));
    }
    let tab = table_of(&doc, &["preset", "PFC max abs offset"], 6);
    for row in &tab.rows {
        let m = &runs[row[0].as_str()];
        let what = |c: usize| format!("results.md {} {}", row[0], tab.header[c]);
        for (c, kind) in [(1, "pfc"), (2, "pfc-ndo"), (3, "sdre"), (4, "iol-eso")] {
            check(&what(c), cell_num(&row[c]), f(&m[kind]["max_abs_offset"]));
        }
        check(&what(5), cell_num(&row[5]), f(&m["pfc-ndo"]["iae"]));
        check(&what(6), cell_num(&row[6]), f(&m["pfc-ndo"]["recovery_time"]));
        check(&what(7), cell_num(&row[7]), f(&m["iol-eso"]["recovery_time"]));
    }
    let text = flat(&doc);
    let tv = |p: &str, k: &str| runs[p][k]["u_total_variation"].as_f64().unwrap();
    // 1. noise in the command
    says(&text, "the total variation of its command is ", tv("fig4", "pfc-ndo"));
    says(&text, "deg in fig4 against ", tv("fig2", "pfc-ndo"));
    says(&text, "(the same plant without noise), ", tv("fig4", "pfc-ndo") / tv("fig4", "pfc"));
    says(&text, "plain PFC's ", tv("fig4", "pfc"));
    // 2. the d1 estimate: metrics.json and trace.csv of fig4 and fig2
    let steady = |p: &str, ch: usize| runs[p]["pfc-ndo"]["ndo_rms_error_steady"][ch].as_f64().unwrap();
    let d_rms = |ch: &str| {
        let m = &runs["fig4"]["pfc-ndo"];
        let windows: Vec<(f64, f64)> = m["offsets"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| (o["t0"].as_f64().unwrap(), o["t1"].as_f64().unwrap()))
            .collect();
        let v: Vec<f64> = csv_rows(&t.join("fig4/pfc-ndo/trace.csv"))
            .iter()
            .filter(|row| {
                let tt: f64 = row["t"].parse().unwrap();
                windows.iter().any(|(a, b)| tt >= a - 1e-9 && tt <= b + 1e-9)
            })
            .map(|row| row[ch].parse().unwrap())
            .collect();
        (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
    };
    let (d1, d2) = (d_rms("d1"), d_rms("d2"));
    says(&text, "the NDO's d1 error (`ndo_rms_error_steady`) is ", steady("fig4", 0));
    says(&text, "in the same windows) has an RMS of ", d1);
    says(&text, "a signal-to-noise ratio of ", d1 / steady("fig4", 0));
    says(&text, "Without noise (fig2) the error there is ", steady("fig2", 0));
    says(&text, "fares better: error ", steady("fig4", 1));
    says(&text, "deg/s² against an RMS of ", d2);
    says(&text, "deg/s² (a ratio of ", d2 / steady("fig4", 1));
    // 3. IOL + ESO with equal noise
    let eq = compare(t, "fig4-equal", "fig4", &["--equal-noise", "--controllers", "iol-eso"]);
    let (paper, equal) = (&runs["fig4"]["iol-eso"], &eq["iol-eso"]);
    let n = after(&text, "its max |offset| in fig4 goes from ", 2);
    check("finding 3 offset", Some(n[0]), f(&paper["max_abs_offset"]));
    check("finding 3 offset, equal noise", Some(n[1]), f(&equal["max_abs_offset"]));
    let n = after(&text, "its IAE from ", 2);
    check("finding 3 IAE", Some(n[0]), f(&paper["iae"]));
    check("finding 3 IAE, equal noise", Some(n[1]), f(&equal["iae"]));
    let n = after(&text, "its total variation of u from ", 2);
    check("finding 3 TV", Some(n[0]), f(&paper["u_total_variation"]));
    check("finding 3 TV, equal noise", Some(n[1]), f(&equal["u_total_variation"]));
    // 4. preview: the no-preview condition
    let file = scenario_file(t, "fig2", "no-preview", &[("kind = \"eq27\"", "kind = \"eq27\"\npreview = false")], "");
    let blind = compare(t, "no-preview", &file, &[]);
    let n = after(&text, "fig2 IAE goes from ", 2);
    check("finding 4 IAE", Some(n[0]), f(&runs["fig2"]["pfc-ndo"]["iae"]));
    check("finding 4 IAE, no preview", Some(n[1]), f(&blind["pfc-ndo"]["iae"]));
    let n = after(&text, "worse than IOL + ESO (", 2);
    check("finding 4 IOL + ESO", Some(n[0]), f(&runs["fig2"]["iol-eso"]["iae"]));
    check("finding 4 SDRE", Some(n[1]), f(&runs["fig2"]["sdre"]["iae"]));
    // the summary of the claims table
    let offsets: Vec<f64> =
        runs.values().flat_map(|m| ["pfc", "sdre"].map(|k| m[k]["max_abs_offset"].as_f64().unwrap())).collect();
    let n = after(&text, "PFC and SDRE keep an offset of ", 2);
    check("smallest PFC / SDRE offset", Some(n[0]), Some(offsets.iter().copied().fold(f64::INFINITY, f64::min)));
    check("largest PFC / SDRE offset", Some(n[1]), Some(offsets.iter().copied().fold(0.0, f64::max)));
}

/// The fig2 conditions of the robustness study, as `reproduce` builds them.
fn condition(t: &Path, label: &str) -> String {
    let (name, edits, extra): (&str, Vec<(&str, &str)>, &str) = match label {
        "the paper's loop (fig2)" => return "fig2".into(),
        "5 ms latency" => ("latency-5ms", vec![], "\n[loop]\ninput_delay = 0.005\n"),
        "10 ms latency" => ("latency-10ms", vec![], "\n[loop]\ninput_delay = 0.010\n"),
        "0.1 s lag + 150 rad/s, 0.7 mode" => (
            "servo-lag-mode",
            vec![(
                "command_limit = 20.0",
                "command_limit = 20.0\nmodel = \"lag+second-order\"\nnatural_frequency = 150.0\ndamping = 0.7",
            )],
            "",
        ),
        "second-order servo in place of the lag, 150 rad/s, 0.7 (linearly unstable)" => (
            "servo",
            vec![(
                "command_limit = 20.0",
                "command_limit = 20.0\nmodel = \"second-order\"\nnatural_frequency = 150.0\ndamping = 0.7",
            )],
            "",
        ),
        "Dryden, sigma 3 m/s, L 533.4 m" => {
            ("dryden", vec![], "\n[gust]\nkind = \"dryden\"\nsigma = 3.0\nlength = 533.4\n")
        }
        "d2 a 2 Hz sine (232 deg/s²)" => {
            ("sine-d2", vec![("d2 = 232.0", "d2 = { kind = \"sine\", amplitude = 232.0, frequency = 2.0 }")], "")
        }
        "preview off" => ("no-preview", vec![("kind = \"eq27\"", "kind = \"eq27\"\npreview = false")], ""),
        other => panic!("unknown condition {other:?}"),
    };
    scenario_file(t, "fig2", name, &edits, extra)
}

/// results.md: the robustness table, findings 6 and 7, and the latency scan.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn robustness_and_latency_are_the_commands() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let doc = read("docs/results.md");
    let tab = table_of(&doc, &["condition", "PFC", "PFC + NDO"], 8);
    let mut by = BTreeMap::new();
    for (i, row) in tab.rows.iter().enumerate() {
        let m = compare(t, &format!("cond-{i}"), &condition(t, &row[0]), &[]);
        for (c, label) in tab.header.iter().enumerate().skip(1) {
            let k = kind_of(label);
            let parts: Vec<&str> = row[c].split(" / ").collect();
            assert_eq!(parts.len(), 3, "{row:?}");
            for (part, key) in parts.iter().zip(["iae", "max_abs_offset", "u_total_variation"]) {
                check(&format!("robustness {} {label} {key}", row[0]), cell_num(part), f(&m[k][key]));
            }
        }
        by.insert(row[0].clone(), m);
    }
    // the latency scan: fig2 with 0, 1, ..., 30 ms of input delay
    let mut scan: BTreeMap<&str, Vec<Value>> = BTreeMap::new();
    for ms in 0..=30u32 {
        let extra = format!("\n[loop]\ninput_delay = {}\n", f64::from(ms) / 1000.0);
        let file = scenario_file(t, "fig2", &format!("delay-{ms}"), &[], &extra);
        let m = compare(t, &format!("delay-{ms}"), &file, &[]);
        for k in KINDS {
            scan.entry(k).or_default().push(m[k].clone());
        }
    }
    let failed = |m: &Value, base: &Value| {
        let off = |m: &Value| m["max_abs_offset"].as_f64().unwrap_or(0.0);
        let tv = |m: &Value| m["u_total_variation"].as_f64().unwrap();
        m["diverged"].as_bool().unwrap() || tv(m) > 3.0 * tv(base) || off(m) > off(base) + 1.0
    };
    let first = |k: &str| scan[k].iter().position(|m| failed(m, &scan[k][0])).map(|p| p as f64);
    let lat = table(&doc, &["controller", "PFC", "PFC + NDO", "SDRE", "IOL + ESO"]);
    for (c, label) in lat.header.iter().enumerate().skip(1) {
        check(&format!("latency scan {label}"), cell_num(&lat.rows[0][c]), first(kind_of(label)));
    }
    // findings 6 and 7
    let text = flat(&doc);
    let tv = |cond: &str, k: &str| by[cond][k]["u_total_variation"].as_f64().unwrap();
    says(&text, "PFC + NDO fails first, from ", first("pfc-ndo").unwrap());
    says(&text, "limit cycle: total variation of u ", tv("10 ms latency", "pfc-ndo"));
    says(&text, "deg at 10 ms against ", tv("the paper's loop (fig2)", "pfc-ndo"));
    says(&text, "before IOL + ESO (", first("iol-eso").unwrap());
    says(&text, "ms), PFC (", first("pfc").unwrap());
    says(&text, "ms) and SDRE (", first("sdre").unwrap());
    // finding 7 (corrected): the servo in place of the lag is linearly unstable with
    // every controller and each run a limit cycle; the lag + mode loses only PFC + NDO
    let servo = "second-order servo in place of the lag, 150 rad/s, 0.7 (linearly unstable)";
    let lag = "0.1 s lag + 150 rad/s, 0.7 mode";
    let printed = |cond: &str, k: &str| rpfc(&["margins", "-s", &condition(t, cond), "-c", k, "--alpha", "5"]);
    let pm = |out: &str| printed_margin(out, "PM (deg)").map(|n| n.value);
    let dm = |out: &str| printed_margin(out, "DM (ms)").map(|n| n.value);
    let n = after(&text, "phase margin PFC ", 4);
    let lc = |cond: &str, k: &str| by[cond][k]["limit_cycle_frequency"].as_f64();
    let m = after(&text, "rate-limited limit cycles of the fin at ", 4);
    for (i, k) in KINDS.iter().enumerate() {
        let out = printed(servo, k);
        assert!(out.contains("closed loop: UNSTABLE"), "{k}: {out}");
        check(&format!("finding 7 PM {k}"), Some(n[i]), pm(&out));
        check(&format!("finding 7 limit cycle {k}"), Some(m[i]), lc(servo, k));
    }
    let nd = after(&text, "PFC, SDRE and IOL + ESO stay stable (phase margin ", 6);
    let (n, d) = (&nd[..3], &nd[3..]);
    for (i, k) in ["pfc", "sdre", "iol-eso"].into_iter().enumerate() {
        let out = printed(lag, k);
        assert!(out.contains("closed loop: stable") && by[lag][k]["limit_cycle"] == false, "{k}: {out}");
        check(&format!("finding 7 lag PM {k}"), Some(n[i]), pm(&out));
        check(&format!("finding 7 lag DM {k}"), Some(d[i]), dm(&out));
    }
    let out = printed(lag, "pfc-ndo");
    assert!(out.contains("closed loop: UNSTABLE"), "{out}");
    says(&text, "**PFC + NDO is linearly unstable** (phase margin ", pm(&out).unwrap());
    says(&text, "and its run is a ", lc(lag, "pfc-ndo").unwrap());
    let n = after(&text, "limit cycle of the fin (total variation of u ", 2);
    check("finding 7 lag TV", Some(n[0]), Some(tv(lag, "pfc-ndo")));
    check("finding 7 paper TV", Some(n[1]), Some(tv("the paper's loop (fig2)", "pfc-ndo")));
    let plain = rpfc(&["margins", "-s", "fig2", "-c", "pfc-ndo", "--alpha", "5"]);
    says(&text, "about PFC + NDO's whole delay margin (", dm(&plain).unwrap());
    let dryden = "Dryden, sigma 3 m/s, L 533.4 m";
    let iae = |cond: &str, k: &str| by[cond][k]["iae"].as_f64().unwrap();
    let n = after(&text, "costs IOL + ESO its tracking (IAE ", 4);
    check("finding 7 IAE", Some(n[0]), Some(iae("the paper's loop (fig2)", "iol-eso")));
    check("finding 7 IAE, Dryden", Some(n[1]), Some(iae(dryden, "iol-eso")));
    check("finding 7 TV", Some(n[2]), Some(tv("the paper's loop (fig2)", "iol-eso")));
    check("finding 7 TV, Dryden", Some(n[3]), Some(tv(dryden, "iol-eso")));
    says(&text, "while PFC + NDO keeps its own (", iae(dryden, "pfc-ndo"));
}

/// A controller whose `schedule` is ignored: frozen at its design condition.
struct Frozen<C>(C);

impl<C: rpfc_sim::rpfc_core::Controller> rpfc_sim::rpfc_core::Controller for Frozen<C> {
    fn update(
        &mut self,
        t: f64,
        meas: &rpfc_sim::rpfc_core::Measurement,
        reference: &dyn rpfc_sim::rpfc_core::Reference,
    ) -> f64 {
        self.0.update(t, meas, reference)
    }
    fn reset(&mut self) {
        self.0.reset()
    }
    fn telemetry(&self) -> rpfc_sim::rpfc_core::Telemetry {
        self.0.telemetry()
    }
}

/// The frozen controllers' metrics on a scenario (no CLI command flies them).
fn frozen(text: &str) -> BTreeMap<&'static str, rpfc_sim::metrics::Metrics> {
    use rpfc_sim::controllers::ControllerKind;
    let sc = rpfc_sim::scenario::Scenario::from_toml(text, "climb.toml", "climb").unwrap();
    ControllerKind::ALL
        .iter()
        .map(|&kind| {
            let mut c = Frozen(kind.build(&sc).unwrap());
            let mut noise = rpfc_sim::sensor::NoiseStream::new(sc.seed, sc.noise.stream);
            let run = rpfc_sim::closed_loop::simulate(&sc, &sc.plant(), &mut c, kind.noise_std(&sc), &mut noise);
            (kind.name(), rpfc_sim::metrics::compute(&sc, kind.name(), sc.seed, &run))
        })
        .collect()
}

/// results.md: the climb table and its prose.
#[test]
fn the_climb_is_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let doc = read("docs/results.md");
    let noisy = compare(t, "climb", "climb", &[]);
    // the climb without measurement noise: the [noise] table dropped (the air data keep
    // their bias and noise)
    let climb = rpfc(&["scenarios", "show", "climb"]);
    let quiet = drop_tables(&climb, &["[noise]"]);
    let quiet_file = t.join("climb-quiet.toml");
    std::fs::write(&quiet_file, &quiet).unwrap();
    let calm = compare(t, "climb-quiet", quiet_file.to_str().unwrap(), &[]);
    let (frozen_noisy, frozen_calm) = (frozen(&climb), frozen(&quiet));
    let tab = table_of(&doc, &["controller", "IAE (deg s)", "max offset (deg)"], 4);
    for row in &tab.rows {
        let k = kind_of(&row[0]);
        let m = &noisy[k];
        let w = |c: usize| format!("climb {k} {}", tab.header[c]);
        check(&w(1), cell_num(&row[1]), f(&m["iae"]));
        check(&w(2), cell_num(&row[2]), f(&m["max_abs_offset"]));
        check(&w(3), cell_num(&row[3]), f(&m["u_at_limit_fraction"]).map(|v| 100.0 * v));
        let n = numbers(&row[4]);
        check(&w(4), Some(n[0]), Some(frozen_noisy[k].iae));
        check(&w(4), Some(n[1]), frozen_noisy[k].max_abs_offset);
        let n = numbers(&row[5]);
        check(&w(5), Some(n[0]), f(&calm[k]["max_abs_offset"]));
        check(&w(5), Some(n[1]), frozen_calm[k].max_abs_offset);
        assert!(!frozen_noisy[k].diverged && !m["diverged"].as_bool().unwrap(), "all four fly it stably");
    }
    let text = flat(&doc);
    let at_limit = |runs: &BTreeMap<String, Value>, k: &str| 100.0 * runs[k]["u_at_limit_fraction"].as_f64().unwrap();
    let n = after(&text, "PFC + NDO and IOL + ESO spend ", 2);
    check("climb pfc-ndo at the limit", Some(n[0]), Some(at_limit(&noisy, "pfc-ndo")));
    check("climb iol-eso at the limit", Some(n[1]), Some(at_limit(&noisy, "iol-eso")));
    let n = after(&text, "(noise-driven chatter; without measurement noise ", 2);
    check("quiet climb pfc-ndo at the limit", Some(n[0]), Some(at_limit(&calm, "pfc-ndo")));
    check("quiet climb iol-eso at the limit", Some(n[1]), Some(at_limit(&calm, "iol-eso")));
    // the flight conditions of the climb
    let cond = |mach: &str, alt: &str, alpha: &str| -> Value {
        serde_json::from_str(&rpfc(&[
            "flight-condition",
            "--mach",
            mach,
            "--altitude",
            alt,
            "--alpha",
            alpha,
            "--json",
        ]))
        .unwrap()
    };
    let (start, end) = (cond("3", "6000", "0"), cond("2", "15000", "0"));
    let n = after(&text, "the dynamic pressure falls from ", 2);
    check("climb q start (kPa)", Some(n[0]), Some(start["dynamic_pressure"].as_f64().unwrap() / 1e3));
    check("climb q end (kPa)", Some(n[1]), Some(end["dynamic_pressure"].as_f64().unwrap() / 1e3));
    says(&text, "f2a(0) = ", end["f2_over_alpha"].as_f64().unwrap());
    says(&text, "15 km needs a ", cond("2", "15000", "15")["trim_delta"].as_f64().unwrap().abs());
}

/// paper-notes.md: the standard atmosphere at Table 1's condition.
#[test]
fn the_flight_condition_numbers_are_the_command() {
    let text = flat(&read("docs/paper-notes.md"));
    let c: Value =
        serde_json::from_str(&rpfc(&["flight-condition", "--mach", "3", "--altitude", "6096", "--json"])).unwrap();
    let g = |k: &str| c[k].as_f64().unwrap();
    says(&text, "At 6096 m the 1976 standard atmosphere gives rho = ", g("density"));
    says(&text, "and a = ", g("speed_of_sound"));
    let n = after(&text, "flies V = ", 2);
    check("V at Mach 3, 6096 m", Some(n[0]), Some(g("speed")));
    check("rho at 6096 m", Some(n[1]), Some(g("density")));
    let n = after(&text, "the open-loop poles there are ", 3);
    let poles: Vec<f64> = c["open_loop_poles"].as_array().unwrap().iter().map(|p| p[0].as_f64().unwrap()).collect();
    for (d, p) in n.iter().zip(&poles) {
        check("open-loop pole", Some(*d), Some(*p));
    }
}

/// `rpfc margins` at one point: margins.json.
fn margins_point(t: &Path, name: &str, scenario: &str, kind: &str, alpha: &str, extra: &[&str]) -> Value {
    let out = t.join(name);
    let mut args = vec!["margins", "-s", scenario, "-c", kind, "--alpha", alpha];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    rpfc(&args);
    json(&out.join("margins.json"))
}

/// fig2 at a corner of its box: `signs` over `[Δf1 Δb1 Δf2 Δb2 Δτ Δd1 Δd2 Δd3]`, or the
/// centre.
fn corner_file(t: &Path, signs: &str) -> String {
    let bounds = [0.3, 0.3, 0.3, 0.3, 0.1, 0.0686, 232.0, 1.0];
    let keys = ["f1", "b1", "f2", "b2", "tau", "d1", "d2", "d3"];
    let sign: Vec<f64> = if signs == "centre" {
        vec![0.0; 8]
    } else {
        signs.chars().map(|c| if c == '-' { -1.0 } else { 1.0 }).collect()
    };
    assert_eq!(sign.len(), 8, "{signs}");
    let mut out = drop_tables(&rpfc(&["scenarios", "show", "fig2"]), &["[uncertainty]", "[disturbance]"]);
    out.push_str("\n[uncertainty]\n");
    for j in 0..5 {
        out.push_str(&format!("{} = {:?}\n", keys[j], sign[j] * bounds[j]));
    }
    out.push_str("\n[disturbance]\n");
    for j in 5..8 {
        out.push_str(&format!("{} = {:?}\n", keys[j], sign[j] * bounds[j]));
    }
    let path = t.join(format!("corner{signs}.toml"));
    std::fs::write(&path, out).unwrap();
    path.to_str().unwrap().to_string()
}

/// A margin as `rpfc margins` prints it for one operating point (no files: the figures
/// would cost most of the time), `None` where it prints `-`.
fn printed_margin(stdout: &str, column: &str) -> Option<Num> {
    let key = match column {
        "lower GM (dB)" => "gain margins: lower ",
        "upper GM (dB)" => ", upper ",
        "PM (deg)" => "phase margin: ",
        "DM (ms)" => "delay margin: ",
        "disk α" => "disk margin (balanced): alpha ",
        other => panic!("unknown margin column {other:?}"),
    };
    let at = stdout.find(key).unwrap_or_else(|| panic!("rpfc margins no longer prints {key:?}:\n{stdout}"));
    let rest = &stdout[at + key.len()..];
    if rest.starts_with("- ") || rest.starts_with("-,") {
        return None;
    }
    Some(numbers(rest)[0])
}

/// margins.md: the four controllers on three plants, the crossings, the verification.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn the_margins_tables_are_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let doc = read("docs/margins.md");
    let mut csvs = BTreeMap::new();
    for plant in ["nominal", "fig2", "fig3"] {
        let out = t.join(format!("m0-{plant}"));
        rpfc(&["margins", "-s", plant, "--alpha", "0", "--out", out.to_str().unwrap()]);
        for row in csv_rows(&out.join("margins.csv")) {
            csvs.insert((plant.to_string(), row["controller"].clone()), row);
        }
    }
    let num = |row: &BTreeMap<String, String>, k: &str| row[k].parse::<f64>().ok();
    let tab = table_of(&doc, &["plant", "controller", "lower GM (dB)"], 12);
    for r in &tab.rows {
        let row = &csvs[&(r[0].clone(), kind_of(&r[1]).to_string())];
        let w = |c: usize| format!("margins {} {} {}", r[0], r[1], tab.header[c]);
        check(&w(2), cell_num(&r[2]), num(row, "gm_lower_db"));
        check(&w(3), cell_num(&r[3]), num(row, "gm_upper_db"));
        let pm = numbers(&r[4]);
        check(&w(4), Some(pm[0]), num(row, "pm_deg"));
        check(&w(4), Some(pm[1]), num(row, "crossover_rad_s"));
        check(&w(5), cell_num(&r[5]), num(row, "dm_s").map(|s| 1e3 * s));
        check(&w(6), cell_num(&r[6]), num(row, "disk_alpha"));
        check(&w(7), cell_num(&r[7]), num(row, "disk_gm_db"));
        check(&w(8), cell_num(&r[8]), num(row, "disk_pm_deg"));
    }
    let text = flat(&doc);
    let dm = |plant: &str, k: &str| 1e3 * num(&csvs[&(plant.to_string(), k.to_string())], "dm_s").unwrap();
    let pfc_sdre: Vec<f64> = ["nominal", "fig2", "fig3"].iter().flat_map(|p| [dm(p, "pfc"), dm(p, "sdre")]).collect();
    let n = after(&text, "(PFC and SDRE: ", 2);
    check("PFC and SDRE smallest DM", Some(n[0]), Some(pfc_sdre.iter().copied().fold(f64::INFINITY, f64::min)));
    check("PFC and SDRE largest DM", Some(n[1]), Some(pfc_sdre.iter().copied().fold(0.0, f64::max)));
    let fig2 = |k: &str, col: &str| num(&csvs[&("fig2".to_string(), k.to_string())], col).unwrap();
    says(&text, "on fig2 at alpha = 0, ", fig2("pfc-ndo", "pm_deg"));
    says(&text, "deg of phase margin at ", fig2("pfc-ndo", "crossover_rad_s"));
    says(&text, "rad/s and **", dm("fig2", "pfc-ndo"));
    says(&text, "less than one control period**, against ", dm("fig2", "pfc"));
    says(&text, "ms for PFC and ", dm("fig2", "sdre"));
    // the crossings of the nominal PFC + NDO loop
    let nominal = margins_point(t, "nominal-pfc-ndo", "nominal", "pfc-ndo", "0", &[]);
    let cross = table(&doc, &["crossing", "frequency (rad/s)", "margin"]);
    let (mut gain, mut phase) = (0, 0);
    for r in &cross.rows {
        let (list, key, i) = match r[0].as_str() {
            "gain" => (&nominal["crossings"]["gain"], "phase_margin_deg", &mut gain),
            "phase" => (&nominal["crossings"]["phase"], "gain_margin_db", &mut phase),
            other => panic!("{other}"),
        };
        let c = &list[*i];
        *i += 1;
        check("crossing frequency", cell_num(&r[1]), f(&c["frequency_rad_s"]));
        check("crossing margin", cell_num(&r[2]), f(&c[key]));
    }
    assert_eq!((gain, phase), (nominal["crossings"]["gain"].as_array().unwrap().len(), 2));
    // --verify: the delays flown
    let v = margins_point(t, "verify", "fig2", "pfc-ndo", "0", &["--verify"]);
    let delays: Vec<&Value> =
        v["verification"].as_array().unwrap().iter().filter(|e| e["perturbation"] == "delay").collect();
    assert!(delays[0]["stable"].as_bool().unwrap() && !delays[1]["stable"].as_bool().unwrap());
    let n = after(&text, "nonlinear loop: stable with ", 2);
    check("verify, stable delay (ms)", Some(n[0]), f(&delays[0]["value"]).map(|s| 1e3 * s));
    check("verify, unstable delay (ms)", Some(n[1]), f(&delays[1]["value"]).map(|s| 1e3 * s));
    // --verify: the nonlinear margins, bisected
    let nl = &v["nonlinear_margins"];
    let n = after(&text, "On fig2, PFC + NDO, alpha = 0: delay ", 6);
    for (i, (key, scale)) in [("delay_s", 1e3), ("gain_upper_db", 1.0), ("gain_lower_db", 1.0)].into_iter().enumerate()
    {
        check(&format!("nonlinear margins {key} linear"), Some(n[2 * i]), f(&nl[key]["linear"]).map(|x| scale * x));
        check(
            &format!("nonlinear margins {key} nonlinear"),
            Some(n[2 * i + 1]),
            f(&nl[key]["nonlinear"]).map(|x| scale * x),
        );
    }
    // the noise prediction per unit of sensor noise
    says(&text, "NDO at alpha = 0: ", f(&v["noise"]["by_sensor"]["alpha"]["u_rms_per_std"]).unwrap());
    // --loop sensors: the multi-loop disk margin and each sensor alone
    let s = margins_point(t, "sensors", "fig2", "pfc-ndo", "0", &["--loop", "sensors"]);
    let n = after(&text, "multi-loop disk α ", 3);
    check("multi-loop disk alpha", Some(n[0]), f(&s["disk_margin"]["alpha"]));
    check("multi-loop disk gain", Some(n[1]), f(&s["disk_margin"]["gain_db"][1]));
    check("multi-loop disk phase", Some(n[2]), f(&s["disk_margin"]["phase_deg"]));
    let alone = s["loop_at_a_time"].as_array().unwrap();
    for (i, name) in ["alpha-sensor", "q-sensor", "delta-sensor"].into_iter().enumerate() {
        assert_eq!(alone[i]["loop"], name);
    }
    let n = after(&text, "deg), against ", 3);
    for (i, d) in n.iter().enumerate() {
        check(&format!("{} alone disk alpha", alone[i]["loop"]), Some(*d), f(&alone[i]["disk_margin"]["alpha"]));
    }
}

/// margins.md: `--verify` at each measurement (fig2 at alpha = 5, the four controllers):
/// the linear and bisected nonlinear margins of each cell, and whether the 0.8x / 1.25x
/// runs agree (exit 1 where they do not).
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn the_sensor_verification_table_is_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let doc = read("docs/margins.md");
    let tab = table_of(&doc, &["break point", "controller", "DM (ms) linear / nonlinear"], 12);
    for r in &tab.rows {
        let (at, kind) = (r[0].as_str(), kind_of(&r[1]));
        let out = tmp.path().join(format!("{at}-{kind}"));
        let o = Command::new(env!("CARGO_BIN_EXE_rpfc"))
            .args(["margins", "-s", "fig2", "-c", kind, "--alpha", "5", "--loop", at, "--verify", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let m = json(&out.join("margins.json"));
        let v = m["verification"].as_array().unwrap();
        let agree = v.iter().all(|x| x["stable"] == x["predicted_stable"]);
        assert_eq!(o.status.code(), Some(if agree { 0 } else { 1 }), "{at} {kind}");
        let said = if v.is_empty() {
            "nothing to fly"
        } else if agree {
            "agree"
        } else {
            "**disagree**"
        };
        assert!(r[5].starts_with(said), "{at} {kind}: the docs say {:?}, the runs {said}", r[5]);
        let n = &m["nonlinear_margins"];
        for (c, key, scale) in [(2, "delay_s", 1e3), (3, "gain_upper_db", 1.0), (4, "gain_lower_db", 1.0)] {
            let what = format!("sensor verification {at} {kind} {key}");
            let cell = numbers(&r[c]);
            check(&format!("{what} linear"), cell.first().copied(), f(&n[key]["linear"]).map(|x| scale * x));
            check(&format!("{what} nonlinear"), cell.get(1).copied(), f(&n[key]["nonlinear"]).map(|x| scale * x));
        }
    }
}

/// margins.md: the sensor-latency table (one period of delay on one measurement, fig2 at
/// alpha = 5) and the PM / omega estimates quoted after it.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn the_sensor_latency_table_is_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let doc = read("docs/margins.md");
    let tab = table_of(&doc, &["delayed measurement", "PFC", "PFC + NDO", "SDRE", "IOL + ESO"], 3);
    let mut printed = BTreeMap::new();
    for r in &tab.rows {
        let ch = r[0].as_str();
        let file = scenario_file(t, "fig2", &format!("fig2-{ch}-delay"), &[], &format!("\n[sensor.{ch}]\ndelay = 1\n"));
        for (c, label) in tab.header.iter().enumerate().skip(1) {
            // exit 1 when a 0.8x / 1.25x check disagrees (PFC's upper gain margin at the
            // Nyquist frequency with alpha late: the rate limit bounds that oscillation)
            let o = Command::new(env!("CARGO_BIN_EXE_rpfc"))
                .args(["margins", "-s", &file, "-c", kind_of(label), "--alpha", "5", "--verify"])
                .output()
                .unwrap();
            assert!(matches!(o.status.code(), Some(0 | 1)), "{ch} {label}: {}", String::from_utf8_lossy(&o.stderr));
            let out = String::from_utf8_lossy(&o.stdout).into_owned();
            check(&format!("latency {ch} {label}"), cell_num(&r[c]), printed_margin(&out, "DM (ms)").map(|n| n.value));
            // the nonlinear bisection beside it
            let cell = numbers(&r[c]);
            let n = after(&out, "nonlinear margins (bisected): delay linear ", 2);
            check(&format!("latency {ch} {label} nonlinear"), cell.get(1).copied(), Some(n[1].value));
            printed.insert((ch.to_string(), kind_of(label)), out);
        }
    }
    let text = flat(&doc);
    let ndo = |ch: &str| &printed[&(ch.to_string(), "pfc-ndo")];
    let after_key = |out: &str, key: &str| {
        let at = out.find(key).unwrap_or_else(|| panic!("rpfc margins no longer prints {key:?}"));
        numbers(&out[at + key.len()..])[0].value
    };
    let n = after(&text, "leaves it 0.82 ms of margin (a phase margin of ", 2);
    check("latency delta PM", Some(n[0]), Some(after_key(ndo("delta"), "phase margin: ")));
    check("latency delta PM frequency", Some(n[1]), Some(after_key(ndo("delta"), " deg at ")));
    let n = after(&text, "The classical `PM / ω` estimate is wrong here (", 2);
    check("latency delta PM / omega", Some(n[0]), Some(after_key(ndo("delta"), "(PM / omega: ")));
    check("latency q PM / omega", Some(n[1]), Some(after_key(ndo("q"), "(PM / omega: ")));
    // IOL + ESO reads only alpha: a late q or fin measurement leaves its loop as it is
    let plain = rpfc(&["margins", "-s", "fig2", "-c", "iol-eso", "--alpha", "5"]);
    let dm = |out: &str| printed_margin(out, "DM (ms)").map(|n| n.value);
    assert_eq!(dm(&printed[&("q".to_string(), "iol-eso")]), dm(&plain));
    assert_eq!(dm(&printed[&("delta".to_string(), "iol-eso")]), dm(&plain));
}

/// margins.md: the worst corners of fig2's box, each value checked at the corner named
/// (a margins run on fig2 at that corner), and PFC at alpha = 10 against the whole sweep.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn the_worst_corners_are_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let doc = read("docs/margins.md");
    let tab = table_of(&doc, &["controller", "alpha (deg)", "lower GM (dB)"], 8);
    let mut at: BTreeMap<(String, String, String), String> = BTreeMap::new();
    for r in &tab.rows {
        let (kind, alpha) = (kind_of(&r[0]), r[1].clone());
        for (c, column) in tab.header.iter().enumerate().skip(2) {
            let cell = &r[c];
            let Some(value) = cell_num(cell) else { continue };
            let corner = cell.split('`').nth(1).unwrap_or_else(|| panic!("no corner in {cell:?}")).to_string();
            let key = (kind.to_string(), alpha.clone(), corner.clone());
            if !at.contains_key(&key) {
                let file = corner_file(t, &corner);
                at.insert(key.clone(), rpfc(&["margins", "-s", &file, "-c", kind, "--alpha", &alpha]));
            }
            let printed = printed_margin(&at[&key], column)
                .unwrap_or_else(|| panic!("{kind} alpha {alpha} at {corner} has no {column}"));
            // both rounded from the same number: within the sum of their half-units
            assert!(
                (value.value - printed.value).abs() <= (value.tol + printed.tol) * (1.0 + 1e-9),
                "worst corner {kind} alpha {alpha} {column} at {corner}: the docs say {}, the command prints {}",
                value.value,
                printed.value
            );
        }
    }
    // PFC at alpha = 10 over the whole box: the worst values, and the corners without an
    // operating point
    let out = t.join("pfc-10");
    rpfc(&["margins", "-s", "fig2", "-c", "pfc", "--alpha", "10", "--corners", "--out", out.to_str().unwrap()]);
    let rows = csv_rows(&out.join("margins.csv"));
    assert_eq!(rows.len(), 257);
    let infeasible: Vec<&String> = rows.iter().filter(|r| r["trim_feasible"] == "false").map(|r| &r["signs"]).collect();
    let text = flat(&doc);
    says(&text, "PFC at alpha = 10 has no operating point at ", infeasible.len() as f64);
    assert!(
        infeasible.iter().all(|s| s.as_bytes()[2] == b'-' && s.as_bytes()[3] == b'+'),
        "the corners without an operating point are those with Δf2 = -30 % and Δb2 = +30 %: {infeasible:?}"
    );
    let stable: Vec<&BTreeMap<String, String>> = rows.iter().filter(|r| r["stable"] == "true").collect();
    let worst = |col: &str, smallest: bool| {
        let v = stable.iter().filter_map(|r| r[col].parse::<f64>().ok());
        if smallest {
            v.fold(f64::INFINITY, f64::min)
        } else {
            v.fold(f64::NEG_INFINITY, f64::max)
        }
    };
    let row = tab.rows.iter().find(|r| r[0] == "PFC" && r[1] == "10").unwrap();
    assert!(stable.iter().all(|r| r["gm_lower_db"].is_empty()), "PFC at 10 has no lower gain margin");
    check("PFC 10 upper GM", cell_num(&row[3]), Some(worst("gm_upper_db", true)));
    check("PFC 10 PM", cell_num(&row[4]), Some(worst("pm_deg", true)));
    check("PFC 10 DM", cell_num(&row[5]), Some(1e3 * worst("dm_s", true)));
    check("PFC 10 disk alpha", cell_num(&row[6]), Some(worst("disk_alpha", true)));
}

#[test]
fn the_number_parser_reads_what_the_docs_print() {
    let same = |s: &str, want: &[(f64, f64)]| {
        let got = numbers(s);
        assert_eq!(got.len(), want.len(), "{s}: {got:?}");
        for (g, (v, tol)) in got.iter().zip(want) {
            assert!((g.value - v).abs() < 1e-12 && (g.tol - tol).abs() < 1e-12 * tol, "{s}: {got:?}");
        }
    };
    same("16.6-27.3 ms", &[(16.6, 0.05), (27.3, 0.05)]);
    same("-13.11 dB, 2.1e-5", &[(-13.11, 0.005), (2.1e-5, 5e-7)]);
    same(
        "IAE 16.7 -> 21.4, f2a(0) = -6.2, +5.68",
        &[(16.7, 0.05), (21.4, 0.05), (0.0, 0.5), (-6.2, 0.05), (5.68, 0.005)],
    );
    same("x1 b2 `++-+` 3875 deg", &[(3875.0, 0.5)]);
    assert!(cell_num("-").is_none());
    assert_eq!(cell_num("±8.82").unwrap().value, 8.82);
    assert!(agrees(Num { value: 3875.0, tol: 0.5 }, 3875.0242) && !agrees(Num { value: 3875.0, tol: 0.5 }, 3876.0));
    assert_eq!(slug("`flight-condition --json`"), "flight-condition---json");
    assert_eq!(slug("IOL + ESO"), "iol--eso");
    assert_eq!(slug("The paper's claims"), "the-papers-claims");
}

/// latency.md: fig2 with a plant-input (or measurement) delay, PFC + NDO with and without
/// `[pfc] model_delay`: the margins and the nonlinear run of every row.
#[test]
fn the_latency_aware_table_is_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let doc = read("docs/latency.md");
    let tab = table_of(&doc, &["input delay", "model delay", "closed loop", "PM (deg)", "DM (ms)"], 8);
    let seconds = |cell: &str| cell_num(cell).map_or(0.0, |n| n.value / 1e3);
    for (i, r) in tab.rows.iter().enumerate() {
        let model = if r[1] == "0" { 0.0 } else { seconds(&r[1]) };
        let extra = if r[0].starts_with("sensors 1 period") {
            "\n[sensor.alpha]\ndelay = 1\n[sensor.q]\ndelay = 1\n[sensor.delta]\ndelay = 1\n".to_string()
        } else if r[0] == "0" {
            String::new()
        } else {
            format!("\n[loop]\ninput_delay = {}\n", seconds(&r[0]))
        };
        let edit = format!("[pfc]\nmodel_delay = {model}\n");
        let file = scenario_file(t, "fig2", &format!("lat-{i}"), &[("[pfc]\n", edit.as_str())], &extra);
        let what = format!("latency.md row {i} ({} / {})", r[0], r[1]);
        let out = rpfc(&["margins", "-s", &file, "-c", "pfc-ndo"]);
        let stable = out.contains("closed loop: stable");
        assert_eq!(stable, r[2] == "stable", "{what}: closed loop {}\n{out}", r[2]);
        check(&format!("{what} PM"), cell_num(&r[3]), printed_margin(&out, "PM (deg)").map(|n| n.value));
        check(&format!("{what} DM"), cell_num(&r[4]), printed_margin(&out, "DM (ms)").map(|n| n.value));
        let m = &compare(t, &format!("lat-{i}"), &file, &["--controllers", "pfc,pfc-ndo"])["pfc-ndo"];
        check(&format!("{what} IAE"), cell_num(&r[5]), f(&m["iae"]));
        check(&format!("{what} offset"), cell_num(&r[6]), f(&m["max_abs_offset"]));
        check(&format!("{what} TV"), cell_num(&r[7]), f(&m["u_total_variation"]));
        let cycle = m["limit_cycle"].as_bool().unwrap();
        assert_eq!(cycle, r[8] != "no", "{what}: limit cycle {}", r[8]);
        if cycle {
            check(
                &format!("{what} cycle frequency"),
                cell_num(r[8].trim_start_matches("fin ")),
                f(&m["limit_cycle_frequency"]),
            );
        }
    }
    // the figures of the prose: plain PFC at 10 ms, compensated against not
    let text = flat(&doc);
    let n = after(&text, "Plain PFC gains nothing (fig2, 10 ms: IAE ", 4);
    let at = |model: &str| {
        let edit = format!("[pfc]\nmodel_delay = {model}\n");
        let file = scenario_file(
            t,
            "fig2",
            &format!("plain-{model}"),
            &[("[pfc]\n", edit.as_str())],
            "\n[loop]\ninput_delay = 0.01\n",
        );
        compare(t, &format!("plain-{model}"), &file, &["--controllers", "pfc"])["pfc"].clone()
    };
    let (aware, paper) = (at("0.01"), at("0"));
    check("plain PFC IAE compensated", Some(n[0]), f(&aware["iae"]));
    check("plain PFC IAE paper", Some(n[1]), f(&paper["iae"]));
    check("plain PFC offset compensated", Some(n[2]), f(&aware["max_abs_offset"]));
    check("plain PFC offset paper", Some(n[3]), f(&paper["max_abs_offset"]));
}

/// results.md: the tuned design on fig2-fig7, each preset with its `[pfc]` and `[ndo]`
/// replaced by those of examples/scenarios/fig2-tuned.toml (what `rpfc reproduce`'s tuned
/// section flies), beside the paper's PFC + NDO.
#[test]
fn the_tuned_design_is_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let doc = read("docs/results.md");
    let design = read("examples/scenarios/fig2-tuned.toml");
    // the design's two tables, as written
    let mut tables = String::new();
    let mut keep = false;
    for line in design.lines() {
        if line.trim().starts_with('[') {
            keep = ["[pfc]", "[ndo]"].iter().any(|t| line.trim().starts_with(t));
        }
        if keep {
            tables.push_str(line);
            tables.push('\n');
        }
    }
    assert!(tables.contains("[pfc]") && tables.contains("[ndo]"), "{design}");
    let tab = table_of(&doc, &["preset", "IAE paper / tuned (deg s)"], 6);
    let mut runs = BTreeMap::new();
    for row in &tab.rows {
        let p = row[0].as_str();
        let paper = compare(t, p, p, &["--controllers", "pfc-ndo"]);
        let text = drop_tables(&rpfc(&["scenarios", "show", p]), &["[pfc]", "[ndo]"]) + "\n" + &tables;
        let file = t.join(format!("{p}-tuned.toml"));
        std::fs::write(&file, text).unwrap();
        let tuned = compare(t, &format!("{p}-tuned"), file.to_str().unwrap(), &["--controllers", "pfc-ndo"]);
        for (c, key) in [(1, "iae"), (2, "max_abs_offset"), (3, "u_total_variation"), (4, "max_abs_u")] {
            let n = numbers(&row[c]);
            assert_eq!(n.len(), 2, "{row:?}");
            check(&format!("tuned {p} {key}, paper"), Some(n[0]), f(&paper["pfc-ndo"][key]));
            check(&format!("tuned {p} {key}, tuned"), Some(n[1]), f(&tuned["pfc-ndo"][key]));
        }
        assert!(
            !paper["pfc-ndo"]["limit_cycle"].as_bool().unwrap() && !tuned["pfc-ndo"]["limit_cycle"].as_bool().unwrap()
        );
        assert_eq!(row[5], "no / no", "{p}");
        runs.insert(p.to_string(), (paper, tuned));
    }
    let text = flat(&doc);
    let iae = |p: &str| {
        let (a, b) = &runs[p];
        b["pfc-ndo"]["iae"].as_f64().unwrap() / a["pfc-ndo"]["iae"].as_f64().unwrap()
    };
    says(&text, "the tuned design's fig2 IAE is ", iae("fig2"));
    let tv = |p: &str, i: usize| [&runs[p].0, &runs[p].1][i]["pfc-ndo"]["u_total_variation"].as_f64().unwrap();
    says(&text, "of u on all six presets, ", 100.0 * (1.0 - tv("fig4", 1) / tv("fig4", 0)));
    assert!(runs.keys().all(|p| tv(p, 1) < tv(p, 0)), "lower on all six");
    let offsets = |i: usize| -> (f64, f64) {
        ["fig2", "fig3", "fig4", "fig5"]
            .iter()
            .map(|p| [&runs[*p].0, &runs[*p].1][i]["pfc-ndo"]["max_abs_offset"].as_f64().unwrap())
            .fold((f64::INFINITY, 0.0), |(a, b), v| (a.min(v), b.max(v)))
    };
    let n = after(&text, "(still above 6 dB), and it keeps ", 2);
    check("tuned offsets fig2-fig5, least", Some(n[0]), Some(offsets(1).0));
    check("tuned offsets fig2-fig5, most", Some(n[1]), Some(offsets(1).1));
    let n = after(&text, "where the paper's tuning keeps ", 2);
    check("paper offsets fig2-fig5, least", Some(n[0]), Some(offsets(0).0));
    check("paper offsets fig2-fig5, most", Some(n[1]), Some(offsets(0).1));
}

/// results.md: the tuned section's verification, both designs against the headline file
/// (`rpfc verify` on fig2 and on examples/scenarios/fig2-tuned.toml).
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn the_tuned_design_verification_is_the_command() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let text = flat(&read("docs/results.md"));
    let headline = root().join("examples/requirements/headline.toml");
    let design = root().join("examples/scenarios/fig2-tuned.toml");
    // per requirement: (cells, failing, worst value) of the matrix
    let verify = |name: &str, scenario: &str| {
        let out = t.join(name);
        let st = Command::new(env!("CARGO_BIN_EXE_rpfc"))
            .arg("verify")
            .arg(&headline)
            .args(["-s", scenario, "-c", "pfc-ndo", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(st.status.code().is_some_and(|c| c <= 1), "{}", String::from_utf8_lossy(&st.stderr));
        let mut by: BTreeMap<String, (usize, usize, f64)> = BTreeMap::new();
        for row in csv_rows(&out.join("matrix.csv")) {
            let e = by.entry(row["requirement"].clone()).or_insert((0, 0, f64::INFINITY));
            // an empty cell: unbounded (no crossing of its kind)
            let m: f64 = row["margin_to_bound"].parse().unwrap_or(f64::INFINITY);
            e.0 += 1;
            e.1 += usize::from(row["pass"] == "FAIL");
            e.2 = e.2.min(m);
        }
        (by, out)
    };
    let (paper, paper_dir) = verify("paper", "fig2");
    let (tuned, tuned_dir) = verify("tuned", design.to_str().unwrap());
    let worst = |dir: &Path, req: &str| {
        csv_rows(&dir.join("matrix.csv"))
            .into_iter()
            .filter(|r| r["requirement"] == req)
            .filter_map(|r| Some((r["margin_to_bound"].parse::<f64>().ok()?, r["value"].parse::<f64>().ok()?)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap()
            .1
    };
    let n = after(&text, "the paper's tuning fails the phase margin (worst ", 2);
    check("paper pm", Some(n[0]), Some(worst(&paper_dir, "phase-margin")));
    check("paper pm cells", Some(n[1]), Some(paper["phase-margin"].1 as f64));
    says(&text, "delay margin at the plant input (worst ", worst(&paper_dir, "delay-margin-input"));
    assert_eq!(paper["delay-margin-input"].1, 771);
    let n = after(&text, "and the delta-sensor delay margin (", 2);
    check("paper dm delta", Some(n[0]), Some(worst(&paper_dir, "delay-margin-delta")));
    check("paper dm delta cells", Some(n[1]), Some(paper["delay-margin-delta"].1 as f64));
    let cells: usize = tuned.values().map(|v| v.0).sum();
    assert!(tuned.values().all(|v| v.1 == 0), "{tuned:?}");
    says(&text, "the tuned design passes all ", cells as f64);
    // the worst values the text gives after `phrase`, in the order of `of` (directory, requirement)
    let worst_after = |phrase: &str, of: &[(&Path, &str)]| {
        let n = after(&text, phrase, of.len());
        for (i, (dir, req)) in of.iter().enumerate() {
            check(req, Some(n[i]), Some(worst(dir, req)));
        }
    };
    let (p, t) = (paper_dir.as_path(), tuned_dir.as_path());
    worst_after("the margins (PM ", &[(p, "phase-margin"), (t, "phase-margin")]);
    worst_after("plant-input DM ", &[(p, "delay-margin-input"), (t, "delay-margin-input")]);
    worst_after(
        "sensor DMs alpha / q / delta ",
        &[
            (p, "delay-margin-alpha"),
            (p, "delay-margin-q"),
            (p, "delay-margin-delta"),
            (t, "delay-margin-alpha"),
            (t, "delay-margin-q"),
        ],
    );
    // the tuned design's delta-sensor margin: no crossing at any condition
    assert!(text.contains("20.7 ms / unbounded, "), "the tuned delta-sensor margin");
    assert!(csv_rows(&tuned_dir.join("matrix.csv"))
        .iter()
        .filter(|r| r["requirement"] == "delay-margin-delta")
        .all(|r| r["value"].is_empty() && r["pass"] == "PASS"));
    worst_after(
        "the plant-input DM with alpha / q late ",
        &[
            (p, "delay-margin-alpha-late"),
            (p, "delay-margin-q-late"),
            (t, "delay-margin-alpha-late"),
            (t, "delay-margin-q-late"),
        ],
    );
    let n = after(&text, "late (alpha / q / fin position: ", 3);
    for (i, req) in
        ["delay-margin-alpha-late", "delay-margin-q-late", "delay-margin-delta-late"].into_iter().enumerate()
    {
        check(req, Some(n[i]), Some(paper[req].1 as f64));
    }
    let n = after(&text, "its gain margin drops from ", 2);
    check("gm paper", Some(n[0]), Some(worst(&paper_dir, "gain-margin")));
    check("gm tuned", Some(n[1]), Some(worst(&tuned_dir, "gain-margin")));
}
