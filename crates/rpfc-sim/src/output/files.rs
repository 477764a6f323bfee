//! Single files: added to an existing rpfc output ([`add_files`]) or written new
//! ([`write_new_file`]), each through a temporary directory and a rename.
//!
//! A figure written outside any rpfc output (`rpfc plot DIR --out FILE`) carries its own
//! proof: its last bytes are a seal holding the SHA-256 of everything before it (an SVG
//! comment after the root element; a PNG `tEXt` chunk before `IEND`), so that a second
//! `plot --out FILE` can tell the figure it wrote (and replace it) from any other file
//! (refused), and from a figure edited since (refused).

use crate::text::escape_controls;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use super::marker::{rename_exchange, rename_noreplace, Entry};
use super::staging::{self, Staging};
use super::*;
use crate::digest::sha256_hex;

/// Add (or replace) files in an existing rpfc output directory, e.g. a figure drawn again
/// by `rpfc plot`. `dir` is the output itself or a directory inside one (a preset's
/// directory of a `reproduce` report, say; the nearest ancestor holding a marker, at most
/// three levels up, is the output): it must be a complete rpfc output whose files are all
/// proven, and a file given here must be absent or one it lists and proves
/// ([`permit`]). The files and the marker are moved into place as a
/// [`StagedDir::commit_adding`] does.
pub fn add_files(dir: &Path, files: &[(&str, &[u8])]) -> Result<(), OutputError> {
    add_files_to(dir, files, true)
}

/// [`add_files`]; with `replace` false a file that exists already (one the output proves,
/// else the output's own check refuses first) is refused with [`OutputError::Replace`].
fn add_files_to(dir: &Path, files: &[(&str, &[u8])], replace: bool) -> Result<(), OutputError> {
    let path = resolve(dir)?;
    let root = path.ancestors().take(4).find(|a| fs::symlink_metadata(a.join(MARKER)).is_ok()).unwrap_or(&path);
    let prefix = path.strip_prefix(root).map(Path::to_path_buf).unwrap_or_default();
    let root = root.to_path_buf();
    let staged = StagedDir::adding_to(&root, OutputKind::Figure, None)?;
    for (name, bytes) in files {
        let ok = Path::new(name).components().count() == 1
            && matches!(Path::new(name).components().next(), Some(std::path::Component::Normal(_)));
        if !ok {
            return Err(OutputError::Refused {
                path: escape_controls(name).into_owned(),
                reason: "not a plain file name",
            });
        }
        let existing = root.join(&prefix).join(name);
        if !replace && fs::symlink_metadata(&existing).is_ok() {
            return Err(OutputError::Replace(shown(&dir.join(name))));
        }
        staged.write(prefix.join(name), bytes)?;
    }
    staged.commit_adding("").map(drop)
}

const SVG_SEAL: &str = "<!-- rpfc figure, sha256 ";
const PNG_KEY: &[u8] = b"rpfc-sha256";

/// `bytes` (an SVG or PNG figure) with its seal appended.
pub(super) fn seal(bytes: &[u8], png: bool) -> Vec<u8> {
    let d = sha256_hex(bytes);
    if !png {
        let mut v = bytes.to_vec();
        v.extend_from_slice(format!("{SVG_SEAL}{d} -->\n").as_bytes());
        return v;
    }
    // a tEXt chunk before IEND (the last 12 bytes): keyword, NUL, text; its CRC
    let at = bytes.len().saturating_sub(12);
    let mut data = PNG_KEY.to_vec();
    data.push(0);
    data.extend_from_slice(sha256_hex(&bytes[..at]).as_bytes());
    let mut chunk = (data.len() as u32).to_be_bytes().to_vec();
    let mut typed = b"tEXt".to_vec();
    typed.extend_from_slice(&data);
    chunk.extend_from_slice(&typed);
    chunk.extend_from_slice(&crc32(&typed).to_be_bytes());
    let mut v = bytes[..at].to_vec();
    v.extend_from_slice(&chunk);
    v.extend_from_slice(&bytes[at..]);
    v
}

/// Whether `bytes` are a figure [`seal`] sealed, unchanged since.
pub(super) fn is_sealed(bytes: &[u8]) -> bool {
    if bytes.starts_with(b"\x89PNG") {
        // ... tEXt(len 4 | "tEXt" | key NUL 64 hex | crc 4) IEND(12)
        let n = bytes.len();
        let chunk = 4 + 4 + PNG_KEY.len() + 1 + 64 + 4;
        if n < 8 + chunk + 12 {
            return false;
        }
        let start = n - 12 - chunk;
        let c = &bytes[start..n - 12];
        let body = &c[8..c.len() - 4];
        return &c[4..8] == b"tEXt"
            && body.starts_with(PNG_KEY)
            && body[PNG_KEY.len()] == 0
            && body[PNG_KEY.len() + 1..] == *sha256_hex(&bytes[..start]).as_bytes()
            && &bytes[n - 8..n - 4] == b"IEND";
    }
    let Ok(text) = std::str::from_utf8(bytes) else { return false };
    let Some(at) = text.rfind(SVG_SEAL) else { return false };
    text[at..] == format!("{SVG_SEAL}{} -->\n", sha256_hex(&bytes[..at]))
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// Write a single figure file atomically (a temporary directory beside it, then a
/// rename). A file inside an rpfc output (the nearest ancestor with a marker, at most
/// three levels up) is added to that output ([`add_files`]: its marker lists it).
/// Elsewhere the figure is sealed (`seal`). An existing file is replaced only with
/// `force` and only when rpfc wrote it: a sealed rpfc figure, unchanged, or a file its
/// output lists and proves. Without `force` such a file is refused with
/// [`OutputError::Replace`]; any other file, whoever wrote it, is refused
/// ([`OutputError::Exists`], or the output's own refusal) with or without `force`.
pub fn write_new_file(file: &Path, bytes: &[u8], force: bool) -> Result<(), OutputError> {
    let given = shown(file);
    let name = file.file_name().ok_or_else(|| refused(file, "not a file name"))?;
    let parent = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let parent = fs::canonicalize(&parent).map_err(io_err(&parent))?;
    if parent.ancestors().take(4).any(|a| fs::symlink_metadata(a.join(MARKER)).is_ok()) {
        return add_files_to(&parent, &[(&name.to_string_lossy(), bytes)], force).map_err(|e| match e {
            OutputError::Replace(_) => OutputError::Replace(given),
            e => e,
        });
    }
    let target = parent.join(name);
    let exists = match fs::symlink_metadata(&target) {
        Ok(m) if m.is_file() => {
            let old = crate::de::read_regular(&target, 1 << 30).map_err(|_| OutputError::Exists(given.clone()))?;
            if !is_sealed(&old) {
                return Err(OutputError::Exists(given));
            }
            if !force {
                return Err(OutputError::Replace(given));
            }
            true
        }
        Ok(_) => return Err(OutputError::Exists(given)),
        Err(_) => false,
    };
    let png = bytes.starts_with(b"\x89PNG");
    let sealed = seal(bytes, png);
    let mut guard = live();
    let staging = std::sync::Arc::new(Staging::new_in(&parent, OutputKind::Figure.name())?);
    guard.push((std::sync::Arc::downgrade(&staging), Vec::new()));
    drop(guard);
    let result = (|| {
        let tmp = staging.path.join("figure");
        fs::write(&tmp, &sealed).map_err(io_err(&tmp))?;
        staging.record(Entry::proven("figure".into(), sealed.len() as u64, sha256_hex(&sealed)))?;
        if exists {
            rename_exchange(&tmp, &target).map_err(io_err(&target))?;
            // the old file is now the temporary's: removed when it is (still) a sealed figure
            let old = crate::de::read_regular(&tmp, 1 << 30).ok();
            if old.as_deref().is_some_and(is_sealed) {
                let _ = fs::remove_file(&tmp);
            } else {
                let kept = parent.join(format!("{}.rpfc-kept-{}", name.to_string_lossy(), std::process::id()));
                let _ = rename_noreplace(&tmp, &kept);
                note(format!("kept the previous {} as {} (it changed while rpfc wrote)", given, shown(&kept)));
            }
            Ok(())
        } else {
            rename_noreplace(&tmp, &target).map_err(|e| {
                if e.kind() == io::ErrorKind::AlreadyExists {
                    OutputError::Exists(given.clone())
                } else {
                    OutputError::Io { path: given.clone(), source: e }
                }
            })
        }
    })();
    let mut guard = live();
    staging::remove_proven(
        &staging.path,
        &staging.entries.lock().unwrap_or_else(|e| e.into_inner()).values().cloned().collect::<Vec<_>>(),
        false,
    );
    guard.retain(|(t, _)| t.upgrade().is_some_and(|t| !std::sync::Arc::ptr_eq(&t, &staging)));
    result
}
