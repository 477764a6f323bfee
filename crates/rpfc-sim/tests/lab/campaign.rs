//! Campaigns through the batch engine: streamed output independent of threads and chunk
//! size; streamed runs equal to runs that keep their trace.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use rpfc_sim::batch::plan::noise_stream;
use rpfc_sim::batch::Exec;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::digest::sha256_hex;
use rpfc_sim::jobs::campaign::manifest::Manifest;
use rpfc_sim::jobs::campaign::merge::Shards;
use rpfc_sim::jobs::campaign::records::runs_csv;
use rpfc_sim::jobs::campaign::sampling::{Distribution, Mode};
use rpfc_sim::jobs::campaign::Campaign;
use rpfc_sim::output::StagedDir;
use rpfc_sim::scenario::Scenario;
use rpfc_sim::{closed_loop, metrics};

fn campaign(samples: usize, shard: Option<(usize, usize)>) -> Campaign {
    Campaign {
        scenario: Scenario::load("fig4").unwrap(),
        seed: 3,
        mode: Mode::MonteCarlo { samples, distribution: Distribution::TruncatedNormal },
        controllers: vec![ControllerKind::Sdre, ControllerKind::IolEso],
        shard,
        equal_noise: false,
        vary: Vec::new(),
    }
}

fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_name() != ".rpfc-output")
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
        .collect();
    v.sort();
    v
}

fn write(c: &Campaign, dir: &Path, exec: Exec) -> usize {
    let staged = StagedDir::new(dir, rpfc_sim::output::OutputKind::Campaign, false).unwrap();
    let progress = AtomicUsize::new(0);
    c.run_into(&staged, &exec, &progress).unwrap();
    staged.commit().unwrap();
    progress.load(Ordering::Relaxed)
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn output_bytes_do_not_depend_on_threads_or_chunks() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign(11, None);
    let reference = tmp.path().join("ref");
    assert_eq!(write(&c, &reference, Exec::default()), 11);
    let expected = files_of(&reference);
    assert_eq!(
        expected.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
        ["campaign.json", "figure.png", "figure.svg", "runs.csv", "summary.json", "summary.md"]
    );
    for (j, exec) in [(1, 1), (2, 1), (2, 3), (1, 4), (2, 11), (3, 100)].into_iter().enumerate() {
        let dir = tmp.path().join(format!("x{j}"));
        write(&c, &dir, Exec { threads: Some(exec.0), chunk: exec.1 });
        assert_eq!(files_of(&dir), expected, "threads {} chunk {}", exec.0, exec.1);
    }
    // the in-memory rows are the streamed file
    let rows = c.run(Some(2), &AtomicUsize::new(0)).unwrap();
    let runs = std::fs::read(reference.join("runs.csv")).unwrap();
    assert_eq!(runs_csv(&rows).into_bytes(), runs);
    // and the digests in campaign.json are those of the files
    let m: Manifest = Manifest::from_json(&std::fs::read_to_string(reference.join("campaign.json")).unwrap()).unwrap();
    for (name, bytes) in &expected {
        if name != "campaign.json" {
            assert_eq!(m.digests[name], sha256_hex(bytes), "{name}");
        }
    }
    m.check().unwrap();
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn shards_merge_into_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    write(&campaign(7, None), &whole, Exec::default());
    let dirs: Vec<_> = (0..3)
        .map(|k| {
            let d = tmp.path().join(format!("s{k}"));
            write(&campaign(7, Some((k, 3))), &d, Exec { threads: Some(1), chunk: 2 });
            d
        })
        .collect();
    let shards = Shards::open(&[dirs[1].clone(), dirs[2].clone(), dirs[0].clone()]).unwrap();
    let merged = tmp.path().join("merged");
    let staged = StagedDir::new(&merged, rpfc_sim::output::OutputKind::Campaign, false).unwrap();
    shards.merge_into(&staged).unwrap();
    staged.commit().unwrap();
    assert_eq!(files_of(&merged), files_of(&whole));
}

#[test]
fn a_streamed_run_equals_a_run_that_keeps_its_trace() {
    let c = campaign(3, None);
    let sc = &c.scenario;
    for i in 0..3 {
        let rows = c.run_one(i).unwrap();
        let (p, _) = c.sample(i);
        let plant = rpfc_sim::plant::Plant::new(
            sc.nominal_airframe(),
            rpfc_sim::plant::Uncertainty { f1: p[0], b1: p[1], f2: p[2], b2: p[3], tau: p[4] },
            rpfc_sim::plant::Disturbance { d1: p[5], d2: p[6], d3: p[7] },
            sc.servo,
        );
        for (row, kind) in rows.iter().zip(&c.controllers) {
            let mut ctrl = kind.build(sc).unwrap();
            let mut noise = noise_stream(c.seed, i);
            let run = closed_loop::simulate(sc, &plant, &mut ctrl, kind.noise_std(sc), &mut noise);
            let m = metrics::compute(sc, kind.name(), c.seed, &run);
            assert_eq!(
                (row.iae.to_bits(), row.u_total_variation.to_bits()),
                (m.iae.to_bits(), m.u_total_variation.to_bits())
            );
            assert_eq!((row.max_abs_offset, row.diverged_at), (m.max_abs_offset, m.diverged_at));
        }
    }
}

#[test]
fn equal_noise_is_recorded_and_changes_only_iol_eso() {
    let mut c = campaign(2, None);
    let plain = c.run(Some(1), &AtomicUsize::new(0)).unwrap();
    c.equal_noise = true;
    assert!(c.manifest().equal_noise);
    let equal = c.run(Some(1), &AtomicUsize::new(0)).unwrap();
    for (a, b) in plain.iter().zip(&equal) {
        assert_eq!(a.controller == ControllerKind::IolEso, a.iae != b.iae, "{:?}", a.controller);
    }
}
