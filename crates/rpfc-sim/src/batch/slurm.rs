//! `--slurm N`: a batch (campaign, envelope or verification) prepared for a Slurm
//! cluster instead of run ([`Submission::prepare`], the one path of the three commands).
//! The output directory `DIR` (a staged, marked rpfc output) gets
//!
//! * `slurm/shard.sh`: one shard, `rpfc <command> ... --shard K/N --out DIR/slurm/shard-K`
//!   with `K = $SLURM_ARRAY_TASK_ID` (a task of a job array);
//! * `slurm/merge.sh`: `rpfc <command> merge --slurm-merge DIR/slurm/shard-0 ... --out DIR`,
//!   which verifies the shards (as `merge` always does) and adds the merged files to `DIR`;
//! * `slurm/submit.sh`: `sbatch --array=0-(N-1) shard.sh`, then `sbatch
//!   --dependency=afterok:<array> merge.sh`; prints both job ids.
//!
//! The scripts hold the absolute path of the rpfc binary and every argument (a scenario
//! file is copied to `slurm/scenario/`, so that the jobs read what was given, from any
//! directory); the jobs run with `--chdir=/`. Every file the jobs write (the shards and
//! their markers, the logs `slurm/shard-K.log` and `slurm/merge.log`, the merged files)
//! is declared in `DIR`'s marker ([`StagedDir::expect`]), so `DIR` stays an rpfc output
//! throughout, and the merge job writes only those files
//! ([`StagedDir::commit_adding`]); a merged directory whose file names only the merge
//! knows (`cases/` of `verify`) is declared as a directory ([`StagedDir::expect_dir`]).

use std::path::{Path, PathBuf};

use super::BatchError;
use crate::output::{self, OutputKind, StagedDir, MARKER};

/// An argument of every shard job.
#[derive(Debug, Clone, PartialEq)]
pub enum JobArg {
    /// Passed as it is.
    Text(String),
    /// A file every job reads (a scenario file, a requirements file): copied into
    /// `slurm/<dir>/` under its own name, and the jobs given the copy's absolute path, so
    /// that they read what was given, from any directory.
    File {
        /// The field it was given as (in errors).
        field: &'static str,
        /// The directory under `slurm/` it is copied into.
        dir: &'static str,
        /// The file as given.
        path: PathBuf,
    },
}

/// A command prepared as Slurm jobs: what the shards and the merge are given, and what
/// they write.
#[derive(Debug, Clone)]
pub struct Submission {
    /// The command (`campaign`, `envelope`, `verify`).
    pub command: &'static str,
    /// Its kind of output.
    pub kind: OutputKind,
    /// The arguments of every shard after the command (without `--shard`, `--out`).
    pub shard_args: Vec<JobArg>,
    /// The arguments of the merge after `<command> merge` (without the directories, `--out`).
    pub merge_args: Vec<String>,
    /// The files a shard directory holds.
    pub shard_files: Vec<String>,
    /// The files the merge adds to the output directory.
    pub merged_files: Vec<String>,
    /// The directories the merge fills with files only it can name (`cases`).
    pub merged_dirs: Vec<String>,
    /// The units of the batch (runs, points, evaluations): at most one shard each.
    pub units: usize,
}

impl Submission {
    /// Stage `out` (refused as [`output::check_target`] refuses it) with the scripts of
    /// `shards` shards and their merge; the caller commits it. `binary`: the absolute
    /// path of the rpfc the jobs run.
    ///
    /// # Errors
    /// `slurm = N: expected between 1 and <units>` ([`BatchError::Invalid`]); an input
    /// file that cannot be read; the output directory's refusals.
    pub fn prepare(&self, out: &Path, force: bool, shards: usize, binary: &Path) -> Result<StagedDir, BatchError> {
        if shards == 0 || shards > self.units {
            return Err(super::invalid(
                "slurm",
                shards,
                &format!("between 1 and {} (at most one shard per unit of the batch)", self.units),
            ));
        }
        let target = output::check_target(out, self.kind, force)?;
        let dir = target.path().to_path_buf();
        let staged = StagedDir::at(target)?;
        let mut args = Vec::with_capacity(self.shard_args.len());
        for a in &self.shard_args {
            match a {
                JobArg::Text(t) => args.push(t.clone()),
                JobArg::File { field, dir: sub, path } => {
                    let shown = output::shown(path);
                    let name = path
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .filter(|n| !n.is_empty() && !n.starts_with('.'))
                        .ok_or_else(|| super::invalid(field, &shown, "a file name (not starting with '.')"))?;
                    let bytes = crate::de::read_regular(path, crate::scenario::MAX_FILE_BYTES)
                        .map_err(|e| super::invalid(field, &shown, &format!("a readable regular file ({e})")))?;
                    staged.write(format!("slurm/{sub}/{name}"), bytes)?;
                    args.push(dir.join("slurm").join(sub).join(name).to_string_lossy().into_owned());
                }
            }
        }
        let shard_files: Vec<&str> = self.shard_files.iter().map(String::as_str).collect();
        let merged_files: Vec<&str> = self.merged_files.iter().map(String::as_str).collect();
        let merged_dirs: Vec<&str> = self.merged_dirs.iter().map(String::as_str).collect();
        SlurmBatch {
            command: self.command,
            binary,
            dir: &dir,
            shards,
            shard_args: args,
            merge_args: self.merge_args.clone(),
            shard_files: &shard_files,
            merged_files: &merged_files,
            merged_dirs: &merged_dirs,
        }
        .write(&staged)?;
        Ok(staged)
    }
}

/// A batch prepared for Slurm.
#[derive(Debug, Clone)]
pub struct SlurmBatch<'a> {
    /// The command (`campaign`, `envelope`).
    pub command: &'a str,
    /// The absolute path of the rpfc binary the jobs run.
    pub binary: &'a Path,
    /// The absolute path of the output directory.
    pub dir: &'a Path,
    /// Shards (array tasks).
    pub shards: usize,
    /// The arguments of every shard after the command (without `--shard`, `--out`).
    pub shard_args: Vec<String>,
    /// The arguments of the merge after `<command> merge` (without the directories, `--out`).
    pub merge_args: Vec<String>,
    /// The files a shard directory holds.
    pub shard_files: &'a [&'a str],
    /// The files the merge adds to the output directory.
    pub merged_files: &'a [&'a str],
    /// The directories the merge fills (files it alone can name).
    pub merged_dirs: &'a [&'a str],
}

/// `s` quoted for a POSIX shell (single quotes; a quote inside as `'\''`).
///
/// ```
/// assert_eq!(rpfc_sim::batch::slurm::quote("a b'c"), r#"'a b'\''c'"#);
/// ```
pub fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn text(p: &Path) -> Result<&str, BatchError> {
    // `%` starts one of sbatch's filename patterns (`%j`, `%a`) in `--output`: refused
    p.to_str().filter(|s| !s.chars().any(crate::text::is_hazard) && !s.contains('%')).ok_or_else(|| {
        super::invalid(
            "--out",
            crate::output::shown(p),
            "a path of printable UTF-8 without '%' for the job scripts (sbatch reads % as a filename pattern)",
        )
    })
}

impl SlurmBatch<'_> {
    /// Write the three scripts into `staged` and declare every file the jobs write.
    pub fn write(&self, staged: &StagedDir) -> Result<(), BatchError> {
        let n = self.shards;
        let dir = text(self.dir)?;
        let rpfc = quote(text(self.binary)?);
        let what = self.command;
        let args = |v: &[String]| v.iter().map(|a| quote(a)).collect::<Vec<_>>().join(" ");
        let shard = format!(
            "#!/usr/bin/env bash\n# One shard of `rpfc {what} --slurm {n}` (a task of the job array submit.sh submits).\nset -euo pipefail\nk=${{SLURM_ARRAY_TASK_ID:?run as a task of the job array of submit.sh}}\nexec {rpfc} {what} {} --shard \"$k/{n}\" --out {}\"$k\" --force\n",
            args(&self.shard_args),
            quote(&format!("{dir}/slurm/shard-")),
        );
        let dirs: Vec<String> = (0..n).map(|k| format!("{dir}/slurm/shard-{k}")).collect();
        let merge = format!(
            "#!/usr/bin/env bash\n# The merge of `rpfc {what} --slurm {n}`: verifies the {n} shards and adds the merged files to the output directory.\nset -euo pipefail\nexec {rpfc} {what} merge --slurm-merge {} --out {}{}\n",
            args(&dirs),
            quote(dir),
            if self.merge_args.is_empty() { String::new() } else { format!(" {}", args(&self.merge_args)) },
        );
        let q = quote(dir);
        let submit = format!(
            r#"#!/usr/bin/env bash
# Written by `rpfc {what} --slurm {n}`: submits the {n} shards as a Slurm job array and the
# merge as a job that starts when every shard has succeeded (afterok). Run it with
# `bash {dir}/slurm/submit.sh`, from any directory; it prints both job ids.
set -euo pipefail
dir={q}
array=$(sbatch --parsable --job-name=rpfc-{what}-shards --array=0-{last} --chdir=/ --output="$dir/slurm/shard-%a.log" "$dir/slurm/shard.sh")
array=${{array%%;*}}
merge=$(sbatch --parsable --job-name=rpfc-{what}-merge --dependency="afterok:$array" --kill-on-invalid-dep=yes --chdir=/ --output="$dir/slurm/merge.log" "$dir/slurm/merge.sh")
merge=${{merge%%;*}}
echo "shards: job $array (array 0-{last}); merge: job $merge (after every shard succeeded)"
"#,
            last = n - 1,
        );
        staged.write("slurm/shard.sh", shard)?;
        staged.write("slurm/merge.sh", merge)?;
        staged.write("slurm/submit.sh", submit)?;
        for k in 0..n {
            staged.expect(format!("slurm/shard-{k}.log"))?;
            for f in self.shard_files.iter().chain([&MARKER]) {
                staged.expect(format!("slurm/shard-{k}/{f}"))?;
            }
        }
        staged.expect("slurm/merge.log")?;
        staged.slurm_submission(self.command);
        for f in self.merged_files {
            staged.expect(f)?;
        }
        for d in self.merged_dirs {
            staged.expect_dir(d)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_hold_absolute_paths_and_the_dependency() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("it's here");
        let staged = StagedDir::new(&dir, crate::output::OutputKind::Campaign, false).unwrap();
        let batch = SlurmBatch {
            command: "campaign",
            binary: Path::new("/opt/rpfc/bin/rpfc"),
            dir: &dir,
            shards: 3,
            shard_args: vec!["--scenario".into(), "fig2".into(), "--require".into(), "a b".into()],
            merge_args: vec!["--log-x".into()],
            shard_files: &["runs.csv"],
            merged_files: &["runs.csv", "campaign.json"],
            merged_dirs: &[],
        };
        batch.write(&staged).unwrap();
        let read = |f: &str| std::fs::read_to_string(staged.path().join(f)).unwrap();
        let d = dir.to_str().unwrap();
        let submit = read("slurm/submit.sh");
        assert!(submit.contains("--array=0-2") && submit.contains("--dependency=\"afterok:$array\""), "{submit}");
        assert!(submit.contains(&format!("dir={}", quote(d))) && submit.contains("--chdir=/"), "{submit}");
        let shard = read("slurm/shard.sh");
        assert!(
            shard.contains("exec '/opt/rpfc/bin/rpfc' campaign '--scenario' 'fig2' '--require' 'a b' --shard \"$k/3\"")
        );
        assert!(shard.contains(&format!("--out {}\"$k\" --force", quote(&format!("{d}/slurm/shard-")))), "{shard}");
        let merge = read("slurm/merge.sh");
        assert!(merge.contains(&format!("merge --slurm-merge {} ", quote(&format!("{d}/slurm/shard-0")))), "{merge}");
        assert!(merge.contains(&format!("--out {} '--log-x'", quote(d))), "{merge}");
        let files = staged.files();
        for f in [
            "slurm/shard-2/runs.csv",
            "slurm/shard-2/.rpfc-output",
            "slurm/shard-0.log",
            "slurm/merge.log",
            "campaign.json",
        ] {
            assert!(files.contains(&f.to_string()), "{f}: {files:?}");
        }
        assert!(!staged.path().join("campaign.json").exists(), "declared, not written");
    }
}
