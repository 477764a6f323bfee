//! `rpfc campaign merge` refuses shards that were changed after the campaign wrote them
//! (exit 2, one line naming the shard directory and the file, nothing written), and
//! merges honest shards into exactly the files one machine writes.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use super::support::files_of;
use super::support::rpfc;
use rpfc_sim::digest::sha256_hex;

const BASE: [&str; 9] = ["campaign", "-s", "fig2", "--samples", "6", "--controllers", "pfc-ndo,sdre", "--seed", "7"];

fn run_ok(args: &[&str], out: &Path) {
    let o = rpfc().args(args).arg("-o").arg(out).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// The shards (0/3, 1/3, 2/3), a shard 2/3 run with --equal-noise, and the one-machine
/// run, made once for every test.
struct Fixture {
    _tmp: tempfile::TempDir,
    shards: Vec<PathBuf>,
    equal_noise_shard: PathBuf,
    whole: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let shards: Vec<PathBuf> = (0..3)
            .map(|k| {
                let d = tmp.path().join(format!("s{k}"));
                run_ok(&[&BASE[..], &["--shard", &format!("{k}/3")]].concat(), &d);
                d
            })
            .collect();
        let equal_noise_shard = tmp.path().join("s2-equal-noise");
        run_ok(&[&BASE[..], &["--shard", "2/3", "--equal-noise"]].concat(), &equal_noise_shard);
        let whole = tmp.path().join("whole");
        run_ok(&BASE, &whole);
        Fixture { _tmp: tmp, shards, equal_noise_shard, whole }
    })
}

/// A fresh copy of the three shards in a new directory.
struct Case {
    dir: tempfile::TempDir,
    shards: Vec<PathBuf>,
}

impl Case {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let shards = fixture()
            .shards
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let d = dir.path().join(format!("shard-{k}"));
                std::fs::create_dir(&d).unwrap();
                for e in std::fs::read_dir(s).unwrap() {
                    let e = e.unwrap();
                    std::fs::copy(e.path(), d.join(e.file_name())).unwrap();
                }
                d
            })
            .collect();
        Self { dir, shards }
    }

    fn out(&self) -> PathBuf {
        self.dir.path().join("merged")
    }

    fn merge(&self, dirs: &[&Path]) -> Output {
        rpfc().args(["campaign", "merge"]).args(dirs).arg("-o").arg(self.out()).output().unwrap()
    }

    fn read(&self, k: usize, file: &str) -> String {
        std::fs::read_to_string(self.shards[k].join(file)).unwrap()
    }

    fn write(&self, k: usize, file: &str, text: &str) {
        std::fs::write(self.shards[k].join(file), text).unwrap();
    }

    fn manifest(&self, k: usize) -> serde_json::Value {
        serde_json::from_str(&self.read(k, "campaign.json")).unwrap()
    }

    fn set_manifest(&self, k: usize, m: &serde_json::Value) {
        self.write(k, "campaign.json", &serde_json::to_string_pretty(m).unwrap());
    }

    /// Record the current digest of `file` in shard `k`'s campaign.json (a tamperer
    /// who covers their tracks).
    fn fix_digest(&self, k: usize, file: &str) {
        let mut m = self.manifest(k);
        m["digests"][file] = sha256_hex(&std::fs::read(self.shards[k].join(file)).unwrap()).into();
        self.set_manifest(k, &m);
    }

    /// Merge shards 0, 1, 2 and expect a refusal naming shard `k`, `file` and `fragment`.
    fn assert_refused(&self, k: usize, file: &str, fragment: &str) {
        let dirs: Vec<&Path> = self.shards.iter().map(PathBuf::as_path).collect();
        let o = self.merge(&dirs);
        assert_refusal(&o, &self.shards[k], file, fragment, &self.out());
    }
}

fn assert_refusal(o: &Output, shard: &Path, file: &str, fragment: &str, out: &Path) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    let named = format!("shard {}: {file}: ", shard.display());
    assert!(err.contains(&named), "expected '{named}' in: {err}");
    assert!(err.contains(fragment), "expected '{fragment}' in: {err}");
    assert!(!out.exists(), "nothing written");
}

/// Data rows of a runs.csv (line 0 is the header).
fn rows(text: &str) -> Vec<String> {
    text.lines().map(str::to_string).collect()
}

fn join(lines: &[String]) -> String {
    lines.iter().map(|l| format!("{l}\n")).collect()
}

/// Replace field `j` of data line `line` (1-based, as in messages) of shard `k`'s runs.csv.
fn edit_field(case: &Case, k: usize, line: usize, j: usize, f: impl Fn(&str) -> String) {
    let mut lines = rows(&case.read(k, "runs.csv"));
    let mut fields: Vec<String> = lines[line - 1].split(',').map(str::to_string).collect();
    fields[j] = f(&fields[j]);
    lines[line - 1] = fields.join(",");
    case.write(k, "runs.csv", &join(&lines));
}

// runs.csv columns
const F1: usize = 3;
const IAE: usize = 11;
const CONTROLLER: usize = 2;
const DIVERGED: usize = 20;

#[test]
fn honest_shards_merge_into_the_one_machine_files() {
    let case = Case::new();
    let o = case.merge(&[&case.shards[2], &case.shards[0], &case.shards[1]]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(files_of(&case.out()), files_of(&fixture().whole));
}

#[test]
fn an_edited_number_fails_its_digest_then_the_summary() {
    let case = Case::new();
    // line 5: run 3 of sdre, not the shard's first run (that one is flown again, below)
    edit_field(&case, 1, 5, IAE, |v| format!("{}", v.parse::<f64>().unwrap() * 2.0 + 1.0));
    case.assert_refused(1, "runs.csv", "SHA-256 differs");
    case.fix_digest(1, "runs.csv");
    case.assert_refused(1, "summary.json", "does not hold the statistics");
}

#[test]
fn a_nan_is_refused() {
    let case = Case::new();
    edit_field(&case, 0, 2, IAE, |_| "NaN".into());
    case.assert_refused(0, "runs.csv", "SHA-256 differs");
    case.fix_digest(0, "runs.csv");
    case.assert_refused(0, "runs.csv", "line 2: iae = 'NaN': expected a finite number");
}

#[test]
fn a_changed_sampled_parameter_is_refused() {
    let case = Case::new();
    edit_field(&case, 2, 4, F1 + 2, |v| format!("{}", v.parse::<f64>().unwrap() * 0.5));
    case.fix_digest(2, "runs.csv");
    case.assert_refused(2, "runs.csv", "line 4: f2 = ");
    case.assert_refused(2, "runs.csv", "but seed 7 samples");
}

#[test]
fn a_changed_controller_label_is_refused() {
    let case = Case::new();
    edit_field(&case, 1, 3, CONTROLLER, |_| "pfc-ndo".into());
    case.assert_refused(1, "runs.csv", "SHA-256 differs");
    case.fix_digest(1, "runs.csv");
    case.assert_refused(1, "runs.csv", "line 3: run 2 of pfc-ndo, expected run 2 of sdre");
}

#[test]
fn a_flipped_divergence_is_refused() {
    let case = Case::new();
    edit_field(&case, 0, 2, DIVERGED, |v| if v == "false" { "true".into() } else { "false".into() });
    case.fix_digest(0, "runs.csv");
    case.assert_refused(0, "runs.csv", "line 2: diverged = true but diverged_at is empty");
}

#[test]
fn swapped_rows_are_refused() {
    let case = Case::new();
    let mut lines = rows(&case.read(1, "runs.csv"));
    lines.swap(1, 3); // run 2 of pfc-ndo and run 3 of pfc-ndo
    case.write(1, "runs.csv", &join(&lines));
    case.assert_refused(1, "runs.csv", "SHA-256 differs");
    case.fix_digest(1, "runs.csv");
    case.assert_refused(1, "runs.csv", "line 2: run 3 of pfc-ndo, expected run 2 of pfc-ndo");
}

#[test]
fn a_duplicated_row_is_refused() {
    let case = Case::new();
    let mut lines = rows(&case.read(2, "runs.csv"));
    let dup = lines[4].clone(); // the shard's last row
    lines.push(dup);
    case.write(2, "runs.csv", &join(&lines));
    case.fix_digest(2, "runs.csv");
    case.assert_refused(2, "runs.csv", "line 6: a row beyond the shard's runs 4..6");
    // a duplicate in the middle, the last row dropped: same length, wrong order
    let mut lines = rows(&case.read(2, "runs.csv"));
    lines.truncate(5);
    let dup = lines[1].clone();
    lines.insert(2, dup);
    lines.truncate(5);
    case.write(2, "runs.csv", &join(&lines));
    case.fix_digest(2, "runs.csv");
    case.assert_refused(2, "runs.csv", "line 3: run 4 of pfc-ndo, expected run 4 of sdre");
}

#[test]
fn a_missing_row_is_refused() {
    let case = Case::new();
    let mut lines = rows(&case.read(0, "runs.csv"));
    lines.pop();
    case.write(0, "runs.csv", &join(&lines));
    case.fix_digest(0, "runs.csv");
    case.assert_refused(0, "runs.csv", "ends before run 1 of sdre");
}

#[cfg(unix)]
#[test]
fn a_device_or_an_oversized_file_is_refused_without_reading_it() {
    let case = Case::new();
    let runs = case.shards[1].join("runs.csv");
    std::fs::remove_file(&runs).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &runs).unwrap();
    case.assert_refused(1, "runs.csv", "not a regular file");
    std::fs::remove_file(&runs).unwrap();
    std::fs::File::create(&runs).unwrap().set_len(1 << 30).unwrap(); // sparse
    case.assert_refused(1, "runs.csv", "1073741824 bytes: more than the");
}

#[test]
fn a_path_as_scenario_name_is_refused() {
    let case = Case::new();
    let mut m = case.manifest(1);
    m["scenario"] = "../../evil".into();
    case.set_manifest(1, &m);
    case.assert_refused(1, "campaign.json", "expected a plain name");
}

#[test]
fn shards_with_and_without_equal_noise_do_not_merge() {
    let case = Case::new();
    let f = fixture();
    let o = case.merge(&[&case.shards[0], &case.shards[1], &f.equal_noise_shard]);
    assert_refusal(&o, &f.equal_noise_shard, "campaign.json", "another equal_noise than shard", &case.out());
    // nor when the key is flipped by hand
    let mut m = case.manifest(2);
    m["equal_noise"] = true.into();
    case.set_manifest(2, &m);
    case.assert_refused(2, "campaign.json", "another equal_noise");
}

#[test]
fn an_unknown_key_in_the_manifest_is_refused() {
    let case = Case::new();
    let mut m = case.manifest(0);
    m["scenario_path"] = "/etc/passwd".into();
    case.set_manifest(0, &m);
    case.assert_refused(0, "campaign.json", "unknown field `scenario_path`");
    // and a key missing
    let mut m = case.manifest(0);
    m.as_object_mut().unwrap().remove("scenario_path");
    m.as_object_mut().unwrap().remove("digests");
    case.set_manifest(0, &m);
    case.assert_refused(0, "campaign.json", "missing field `digests`");
}

#[test]
fn a_changed_summary_fails_its_digest_then_the_recomputation() {
    let case = Case::new();
    let md = case.read(2, "summary.md").replace("| pfc-ndo | 2 | 0 |", "| pfc-ndo | 2 | 1 |");
    assert_ne!(md, case.read(2, "summary.md"));
    case.write(2, "summary.md", &md);
    case.assert_refused(2, "summary.md", "SHA-256 differs");
    case.fix_digest(2, "summary.md");
    case.assert_refused(2, "summary.md", "does not hold the statistics");
}

#[test]
fn a_changed_scenario_or_setting_is_refused() {
    let case = Case::new();
    let mut m = case.manifest(1);
    let toml = m["scenario_toml"].as_str().unwrap().replace("duration = 10.0", "duration = 9.0");
    m["scenario_toml"] = toml.into();
    case.set_manifest(1, &m);
    case.assert_refused(1, "campaign.json", "another scenario_toml than shard");
    let mut m = case.manifest(1);
    m["scenario_toml"] = "duration = -1\n".into();
    case.set_manifest(1, &m);
    case.assert_refused(1, "campaign.json", "scenario_toml: ");
    let mut m = fixture_manifest(1);
    m["bounds"][0] = 0.5.into();
    case.set_manifest(1, &m);
    case.assert_refused(1, "campaign.json", "differ from the scenario's");
    let mut m = fixture_manifest(1);
    m["runs"] = serde_json::json!([2, 5]);
    case.set_manifest(1, &m);
    case.assert_refused(1, "campaign.json", "runs = [2, 5]: expected [2, 4]");
    let mut m = fixture_manifest(1);
    m["rpfc_version"] = "0.0.1".into();
    case.set_manifest(1, &m);
    case.assert_refused(1, "campaign.json", "written by rpfc \"0.0.1\"");
}

fn fixture_manifest(k: usize) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixture().shards[k].join("campaign.json")).unwrap()).unwrap()
}

/// The scenario edited the same way in every shard's campaign.json (a consistent edit
/// no digest covers): merge flies each shard's first run again from the manifest and
/// its rows no longer match.
#[test]
fn a_consistent_scenario_edit_is_caught_by_flying_a_run_again() {
    let case = Case::new();
    for k in 0..3 {
        let mut m = case.manifest(k);
        let toml = m["scenario_toml"].as_str().unwrap().replace("duration = 10.0", "duration = 9.0");
        m["scenario_toml"] = toml.into();
        case.set_manifest(k, &m);
    }
    case.assert_refused(0, "runs.csv", "flown again from campaign.json");
    // and a forged metric with every digest and summary fixed up: also caught (run 0 is
    // the first of shard 0)
    let case = Case::new();
    edit_field(&case, 0, 2, IAE, |v| format!("{}", v.parse::<f64>().unwrap() * 0.5));
    case.fix_digest(0, "runs.csv");
    let o = case.merge(&[&case.shards[0], &case.shards[1], &case.shards[2]]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!case.out().exists());
}
