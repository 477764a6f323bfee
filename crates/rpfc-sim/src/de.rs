//! Exact readers. Serde readers shared by the scenario file and the world's settings:
//! fixed-size arrays of numbers that must have exactly `N` elements (serde's own array
//! visitor ignores extra elements) and lists of `[a, b]` pairs, with errors that name the
//! field. And input files read safely: every file rpfc reads (scenarios, shards, traces,
//! markers) is opened without blocking (`O_NONBLOCK`: a FIFO or a device never makes rpfc
//! wait), checked to be a regular file on the opened descriptor (`fstat`, so nothing can
//! be swapped in between a check and the open), and read up to a limit ([`open_regular`],
//! [`read_regular`], [`read_text`]).
//!
//! And the one pretty-JSON writer of every JSON file rpfc writes ([`json_text`]).
//!
//! A bottom file: it imports nothing of the crate.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, SeqAccess, Visitor};

/// Read a list of `[a, b]` pairs (each exactly two numbers); `field` names the list.
pub(crate) fn number_pairs<'de, D: Deserializer<'de>>(
    d: D,
    field: &str,
    what: &str,
) -> Result<Vec<[f64; 2]>, D::Error> {
    d.deserialize_seq(NumberPairs { field, what })
}

pub(crate) struct ExactNumbers<'a, const N: usize> {
    pub(crate) field: &'a str,
    pub(crate) what: &'a str,
}

impl<'de, const N: usize> Visitor<'de> for ExactNumbers<'_, N> {
    type Value = [f64; N];

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}: exactly {N} numbers {}", self.field, self.what)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = [0.0; N];
        let mut found = 0usize;
        let mut ended = false;
        while found < N && !ended {
            match seq.next_element::<f64>() {
                Ok(Some(v)) => {
                    out[found] = v;
                    found += 1;
                }
                Ok(None) => ended = true,
                Err(e) => return Err(de::Error::custom(format_args!("{}[{found}]: {e}", self.field))),
            }
        }
        // count (and consume) whatever follows, of any type
        while !ended && seq.next_element::<IgnoredAny>()?.is_some() {
            found += 1;
        }
        if found == N {
            Ok(out)
        } else {
            Err(de::Error::custom(format_args!(
                "{}: expected exactly {N} numbers {}, found {found} element{}",
                self.field,
                self.what,
                if found == 1 { "" } else { "s" }
            )))
        }
    }
}

impl<'de, const N: usize> DeserializeSeed<'de> for ExactNumbers<'_, N> {
    type Value = [f64; N];

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_seq(self)
    }
}

pub(crate) struct NumberPairs<'a> {
    pub(crate) field: &'a str,
    pub(crate) what: &'a str,
}

impl<'de> Visitor<'de> for NumberPairs<'_> {
    type Value = Vec<[f64; 2]>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}: a list of {}", self.field, self.what)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        loop {
            let field = format!("{}[{}]", self.field, out.len());
            match seq.next_element_seed(ExactNumbers::<2> { field: &field, what: self.what })? {
                Some(p) => out.push(p),
                None => return Ok(out),
            }
        }
    }
}

/// Why an input could not be read (a short reason; the caller names the file).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// Opening or reading failed.
    #[error("cannot read: {0}")]
    Io(#[from] io::Error),
    /// A directory, FIFO, socket or device.
    #[error("not a regular file (a {0})")]
    NotRegular(&'static str),
    /// Larger than the limit.
    #[error("{size} bytes: more than the {limit} bytes it can hold")]
    TooLarge {
        /// Its size.
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// Not UTF-8.
    #[error("not UTF-8 text")]
    NotText,
}

impl InputError {
    /// Whether the file does not exist.
    pub fn is_not_found(&self) -> bool {
        matches!(self, InputError::Io(e) if e.kind() == io::ErrorKind::NotFound)
    }
}

fn kind_of(ft: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if ft.is_fifo() {
            return "FIFO";
        }
        if ft.is_socket() {
            return "socket";
        }
        if ft.is_block_device() || ft.is_char_device() {
            return "device";
        }
    }
    if ft.is_dir() {
        "directory"
    } else if ft.is_symlink() {
        "symbolic link"
    } else {
        "special file"
    }
}

/// Open `path` for reading without blocking, and check on the descriptor that it is a
/// regular file of at most `limit` bytes. The returned reader never yields more than
/// `limit + 1` bytes (a file that grows meanwhile is caught by its reader's own check).
pub fn open_regular(path: &Path, limit: u64) -> Result<(io::Take<File>, u64), InputError> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        options.custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32);
    }
    let file = options.open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(InputError::NotRegular(kind_of(meta.file_type())));
    }
    #[cfg(unix)]
    {
        // a regular file ignores O_NONBLOCK; cleared all the same, for the readers after
        let flags = rustix::fs::fcntl_getfl(&file).map_err(io::Error::from)?;
        rustix::fs::fcntl_setfl(&file, flags - rustix::fs::OFlags::NONBLOCK).map_err(io::Error::from)?;
    }
    if meta.len() > limit {
        return Err(InputError::TooLarge { size: meta.len(), limit });
    }
    Ok((file.take(limit.saturating_add(1)), meta.len()))
}

/// The bytes of a regular file of at most `limit` bytes ([`open_regular`]).
pub fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, InputError> {
    let (mut f, len) = open_regular(path, limit)?;
    let mut bytes = Vec::with_capacity(len.min(limit) as usize);
    f.read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge { size: bytes.len() as u64, limit });
    }
    Ok(bytes)
}

/// The text of a regular UTF-8 file of at most `limit` bytes ([`open_regular`]).
pub fn read_text(path: &Path, limit: u64) -> Result<String, InputError> {
    String::from_utf8(read_regular(path, limit)?).map_err(|_| InputError::NotText)
}

/// `v` as pretty JSON with a trailing newline: the text of every JSON file rpfc writes
/// (`empty` if it cannot be serialized, which rpfc's own types never are).
pub fn json_text<T: serde::Serialize + ?Sized>(v: &T, empty: &str) -> String {
    let mut s = serde_json::to_string_pretty(v).unwrap_or_else(|_| empty.into());
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fifo_is_refused_without_waiting() {
        let d = tempfile::tempdir().unwrap();
        let fifo = d.path().join("f");
        rustix::fs::mkfifoat(rustix::fs::CWD, &fifo, rustix::fs::Mode::from_raw_mode(0o600)).unwrap();
        let e = read_regular(&fifo, 10).unwrap_err();
        assert!(e.to_string().contains("FIFO"), "{e}");
        assert!(read_regular(d.path(), 10).unwrap_err().to_string().contains("directory"));
        std::fs::write(d.path().join("big"), "12345").unwrap();
        assert!(matches!(read_regular(&d.path().join("big"), 4), Err(InputError::TooLarge { .. })));
        assert_eq!(read_text(&d.path().join("big"), 5).unwrap(), "12345");
        assert!(read_regular(&d.path().join("none"), 5).unwrap_err().is_not_found());
    }
}
