//! The values of one statistic over a campaign's runs, in bounded memory, for exact
//! percentiles.
//!
//! Up to [`IN_MEMORY`] values are held in memory (sorted at the end, as a campaign always
//! did). Past that, every value goes to an anonymous temporary file (unlinked at once:
//! nothing is left behind, even when rpfc is killed), and at the end the file is sorted
//! externally (sorted runs of [`CHUNK`] values, then one k-way merge), streaming past the
//! nearest-rank percentiles, which are therefore exactly those of the sorted values, and
//! [`FIGURE_POINTS`] evenly spaced order statistics for the figure. Memory then stays
//! under about [`CHUNK`] x 8 bytes (8 MB) per statistic being sorted, one at a time,
//! whatever the number of runs.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{self, BufWriter, Read as _, Seek as _, Write as _};

use crate::timing::percentile_sorted;

/// Values held in memory before the rest are spilled to a temporary file.
pub const IN_MEMORY: usize = 1 << 17;
/// Values sorted in memory at a time when a spilled statistic is sorted.
pub const CHUNK: usize = 1 << 20;
/// Order statistics kept for the figure of a spilled statistic.
pub const FIGURE_POINTS: usize = 1 << 16;

/// The error of a statistic's temporary file, as the batch error it is.
pub fn spill_err(source: io::Error) -> crate::batch::BatchError {
    crate::batch::BatchError::Io {
        file: "a temporary file of the statistics (in the system's temporary directory)".into(),
        source,
    }
}

/// The percentiles a campaign reports.
const PERCENTILES: [f64; 3] = [50.0, 95.0, 99.0];

/// p50, p95, p99 and max of values, in that order.
pub type Quantiles = [Option<f64>; 4];

/// The values of one statistic (see the module).
#[derive(Debug)]
pub struct Values {
    mem: Vec<f64>,
    spill: Option<BufWriter<File>>,
    len: usize,
    limit: usize,
    figure: Option<Vec<f64>>,
    error: Option<io::Error>,
}

impl Default for Values {
    fn default() -> Self {
        Self::with_limit(IN_MEMORY)
    }
}

/// An 8-byte key whose unsigned order is [`f64::total_cmp`]'s.
fn key(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

fn unkey(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// The 0-based indices of the nearest-rank percentiles of `n` sorted values.
fn rank_indices(n: usize) -> [usize; 3] {
    // the very rule of `percentile_sorted`, without the values
    PERCENTILES.map(|p| (((p / 100.0) * n as f64).ceil() as usize).clamp(1, n) - 1)
}

/// The 0-based indices of the figure's order statistics of `n` values.
fn figure_index(j: usize, n: usize) -> usize {
    // ranks ceil(j n / M), j = 1..=M
    (((j as u128 * n as u128).div_ceil(FIGURE_POINTS as u128)) as usize).clamp(1, n) - 1
}

impl Values {
    /// Values held in memory up to `limit`, then spilled.
    pub fn with_limit(limit: usize) -> Self {
        Self { mem: Vec::new(), spill: None, len: 0, limit, figure: None, error: None }
    }

    /// How many values were pushed.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no value was pushed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether values went to a temporary file.
    pub fn spilled(&self) -> bool {
        self.spill.is_some()
    }

    /// Add one value. An I/O error of the temporary file is kept and returned by
    /// [`Values::quantiles`].
    pub fn push(&mut self, x: f64) {
        self.len += 1;
        if self.spill.is_none() && self.mem.len() < self.limit {
            self.mem.push(x);
            return;
        }
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.spill_one(x) {
            self.error = Some(e);
        }
    }

    fn spill_one(&mut self, x: f64) -> io::Result<()> {
        if self.spill.is_none() {
            let mut w = BufWriter::with_capacity(1 << 16, tempfile::tempfile()?);
            for v in std::mem::take(&mut self.mem) {
                w.write_all(&key(v).to_le_bytes())?;
            }
            self.spill = Some(w);
        }
        let w = self.spill.as_mut().expect("the spill file was just made");
        w.write_all(&key(x).to_le_bytes())
    }

    /// p50 / p95 / p99 / max (nearest rank), exactly as of the sorted values. In memory the
    /// values are sorted in place (and stay, for [`Values::into_figure`]); spilled, they
    /// are sorted externally and the figure's order statistics kept.
    pub fn quantiles(&mut self) -> io::Result<Quantiles> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let Some(w) = self.spill.take() else {
            let v = &mut self.mem;
            v.sort_by(f64::total_cmp);
            return Ok([
                percentile_sorted(v, PERCENTILES[0]),
                percentile_sorted(v, PERCENTILES[1]),
                percentile_sorted(v, PERCENTILES[2]),
                v.last().copied(),
            ]);
        };
        let mut file = w.into_inner().map_err(|e| e.into_error())?;
        let n = self.len;
        let ranks = rank_indices(n);
        let mut out: Quantiles = [None; 4];
        let mut figure = Vec::with_capacity(FIGURE_POINTS.min(n));
        let mut next_figure = 1;
        let mut i = 0usize;
        merge_sorted(&mut file, n, |k| {
            let x = unkey(k);
            for (slot, r) in out.iter_mut().zip(ranks) {
                if r == i {
                    *slot = Some(x);
                }
            }
            let mut drawn = false;
            while next_figure <= FIGURE_POINTS && figure_index(next_figure, n) == i {
                drawn = true;
                next_figure += 1;
            }
            if drawn {
                figure.push(x);
            }
            i += 1;
            if i == n {
                out[3] = Some(x);
            }
        })?;
        self.figure = Some(figure);
        Ok(out)
    }

    /// The values the figure draws, and how many runs they stand for: all of them (sorted
    /// once [`Values::quantiles`] ran) in memory, else the order statistics.
    pub fn into_figure(self) -> (Vec<f64>, usize) {
        let n = self.len;
        match self.figure {
            Some(f) => (f, n),
            None => (self.mem, n),
        }
    }
}

/// Sort the `n` keys of `file` (little-endian u64) and call `each` with them in order.
fn merge_sorted(file: &mut File, n: usize, mut each: impl FnMut(u64)) -> io::Result<()> {
    file.rewind()?;
    let mut runs_file = tempfile::tempfile()?;
    let mut bounds = Vec::new();
    {
        let mut reader = io::BufReader::with_capacity(1 << 16, &mut *file);
        let mut w = BufWriter::with_capacity(1 << 16, &mut runs_file);
        let mut chunk: Vec<u64> = Vec::with_capacity(CHUNK.min(n));
        let mut start = 0usize;
        let mut buf = [0u8; 8];
        let mut read = 0usize;
        while read < n {
            chunk.clear();
            while chunk.len() < CHUNK && read < n {
                reader.read_exact(&mut buf)?;
                chunk.push(u64::from_le_bytes(buf));
                read += 1;
            }
            chunk.sort_unstable();
            for k in &chunk {
                w.write_all(&k.to_le_bytes())?;
            }
            bounds.push((start, start + chunk.len()));
            start += chunk.len();
        }
        w.flush()?;
    }
    // one cursor per sorted run, each with its own buffer, read by offset
    struct Cursor {
        next: usize,
        end: usize,
        buf: Vec<u64>,
        at: usize,
    }
    const BUF: usize = 1 << 13;
    let fill = |c: &mut Cursor, f: &File| -> io::Result<()> {
        use std::os::unix::fs::FileExt as _;
        let take = BUF.min(c.end - c.next);
        let mut bytes = vec![0u8; 8 * take];
        f.read_exact_at(&mut bytes, 8 * c.next as u64)?;
        c.buf.clear();
        c.buf.extend(bytes.chunks_exact(8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes"))));
        c.next += take;
        c.at = 0;
        Ok(())
    };
    let mut cursors: Vec<Cursor> =
        bounds.iter().map(|&(s, e)| Cursor { next: s, end: e, buf: Vec::new(), at: 0 }).collect();
    let mut heap = BinaryHeap::new();
    for (j, c) in cursors.iter_mut().enumerate() {
        fill(c, &runs_file)?;
        if let Some(&k) = c.buf.first() {
            heap.push(Reverse((k, j)));
        }
    }
    while let Some(Reverse((k, j))) = heap.pop() {
        each(k);
        let c = &mut cursors[j];
        c.at += 1;
        if c.at == c.buf.len() && c.next < c.end {
            fill(c, &runs_file)?;
        }
        if c.at < c.buf.len() {
            heap.push(Reverse((c.buf[c.at], j)));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|i| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                match i % 97 {
                    0 => -0.0,
                    1 => 0.0,
                    2 => 1.5,
                    _ => (s >> 11) as f64 / (1u64 << 53) as f64 * 10.0 - 1.0,
                }
            })
            .collect()
    }

    #[test]
    fn the_key_orders_as_total_cmp() {
        let xs = [f64::NEG_INFINITY, -1e300, -1.0, -5e-324, -0.0, 0.0, 5e-324, 1.0, 1e300, f64::INFINITY];
        for w in xs.windows(2) {
            assert!(key(w[0]) < key(w[1]), "{w:?}");
        }
        for x in xs {
            assert_eq!(unkey(key(x)).to_bits(), x.to_bits());
        }
    }

    #[test]
    fn spilled_percentiles_equal_the_sorted_ones() {
        // small limits and chunks by construction: the sizes exercise several sorted runs
        for (n, limit) in [(1, 0), (2, 1), (1000, 10), (70_001, 5), (150_000, 100)] {
            let xs = sample(n, 7 + n as u64);
            let mut mem = Values::with_limit(usize::MAX);
            let mut disk = Values::with_limit(limit);
            for &x in &xs {
                mem.push(x);
                disk.push(x);
            }
            assert!(disk.spilled() && !mem.spilled());
            let (a, b) = (mem.quantiles().unwrap(), disk.quantiles().unwrap());
            for (p, q) in a.iter().zip(&b) {
                assert_eq!(p.map(f64::to_bits), q.map(f64::to_bits), "n {n}");
            }
            let mut sorted = xs.clone();
            sorted.sort_by(f64::total_cmp);
            assert_eq!(a[3], sorted.last().copied());
            let (fig, runs) = disk.into_figure();
            assert_eq!(runs, n);
            assert!(fig.len() <= FIGURE_POINTS && fig.windows(2).all(|w| w[0] <= w[1]));
            assert_eq!(fig.last().map(|x| x.to_bits()), sorted.last().map(|x| x.to_bits()));
            // every figure point is an order statistic at its rank
            if n >= FIGURE_POINTS {
                for (j, x) in fig.iter().enumerate().step_by(997) {
                    assert_eq!(x.to_bits(), sorted[figure_index(j + 1, n)].to_bits());
                }
            }
        }
    }

    #[test]
    fn nothing_pushed_gives_nothing() {
        let mut v = Values::default();
        assert_eq!(v.quantiles().unwrap(), [None; 4]);
        assert_eq!(v.into_figure(), (Vec::new(), 0));
    }
}
