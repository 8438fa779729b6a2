//! How the kernels spread work over threads.
//!
//! Operators run on the host's pool through [`RunContext::parallel_for`];
//! benchmarks and tests call the kernels directly, without a host, so the
//! kernels are written against the small [`Parallel`] trait instead of the
//! context. Every kernel fixes its own chunking (bands of rows whose size
//! depends only on the image size), and every chunk writes only its own
//! rows, so results never depend on the thread count.

use mmpipe_plugin_api::{OpError, RunContext};
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Runs `f` over the chunks of `0..n`: `[0, grain)`, `[grain, 2·grain)`, ...,
/// each exactly once, possibly in parallel and in any order.
pub trait Parallel {
    /// Calls `f` once per chunk of `grain` items (the last may be shorter).
    fn for_each(&self, n: usize, grain: usize, f: &(dyn Fn(Range<usize>) + Sync)) -> Result<(), OpError>;
}

impl Parallel for RunContext<'_> {
    fn for_each(&self, n: usize, grain: usize, f: &(dyn Fn(Range<usize>) + Sync)) -> Result<(), OpError> {
        self.parallel_for(n, grain, f)
    }
}

/// One thread: a plain loop over the chunks, in order.
#[derive(Debug, Clone, Copy, Default)]
pub struct Serial;

impl Parallel for Serial {
    fn for_each(&self, n: usize, grain: usize, f: &(dyn Fn(Range<usize>) + Sync)) -> Result<(), OpError> {
        let grain = grain.max(1);
        let mut begin = 0;
        while begin < n {
            let end = n.min(begin + grain);
            f(begin..end);
            begin = end;
        }
        Ok(())
    }
}

/// A scoped pool of `n` OS threads (the caller's included) that take chunks
/// from a shared counter. For benchmarks and tests; operators use the host's
/// pool.
#[derive(Debug, Clone, Copy)]
pub struct Threads {
    n: usize,
}

impl Threads {
    /// `n` threads (at least one).
    pub fn new(n: usize) -> Self {
        Threads { n: n.max(1) }
    }

    /// As many threads as the machine has cores.
    pub fn available() -> Self {
        Self::new(std::thread::available_parallelism().map_or(1, |n| n.get()))
    }

    /// The thread count.
    pub fn count(&self) -> usize {
        self.n
    }
}

impl Parallel for Threads {
    fn for_each(&self, n: usize, grain: usize, f: &(dyn Fn(Range<usize>) + Sync)) -> Result<(), OpError> {
        let grain = grain.max(1);
        let chunks = n.div_ceil(grain);
        let workers = self.n.min(chunks);
        if workers <= 1 {
            return Serial.for_each(n, grain, f);
        }
        let next = AtomicUsize::new(0);
        let work = || loop {
            let c = next.fetch_add(1, Ordering::Relaxed);
            if c >= chunks {
                break;
            }
            let begin = c * grain;
            f(begin..n.min(begin + grain));
        };
        // A panic in a worker propagates out of `scope`, as from a loop.
        std::thread::scope(|s| {
            for _ in 1..workers {
                s.spawn(work);
            }
            work();
        });
        Ok(())
    }
}

/// Hands disjoint bands of rows of one packed buffer to parallel tasks.
///
/// The buffer is split up front into `rows_per_band`-row bands (a fixed
/// function of the image size), each behind its own lock that only the one
/// task owning the band ever takes, so no task waits and no `unsafe` is
/// needed.
pub(crate) fn for_each_band<T: Send>(
    par: &dyn Parallel,
    data: &mut [T],
    width: usize,
    rows_per_band: usize,
    f: &(dyn Fn(usize, &mut [T]) + Sync),
) -> Result<(), OpError> {
    if width == 0 || data.is_empty() {
        return Ok(());
    }
    let rows_per_band = rows_per_band.max(1);
    let bands: Vec<std::sync::Mutex<&mut [T]>> = data
        .chunks_mut(width * rows_per_band)
        .map(std::sync::Mutex::new)
        .collect();
    par.for_each(bands.len(), 1, &|range| {
        for b in range {
            let mut band = bands[b].lock().unwrap_or_else(|e| e.into_inner());
            f(b * rows_per_band, &mut band);
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn every_implementation_visits_the_same_chunks() {
        for par in [&Serial as &dyn Parallel, &Threads::new(1), &Threads::new(3)] {
            let seen = Mutex::new(Vec::new());
            par.for_each(10, 3, &|r| seen.lock().unwrap().push(r)).unwrap();
            let mut seen = seen.into_inner().unwrap();
            seen.sort_by_key(|r| r.start);
            assert_eq!(seen, vec![0..3, 3..6, 6..9, 9..10]);
        }
    }

    #[test]
    fn bands_cover_every_row_once() {
        let mut data = vec![0u32; 7 * 5];
        for_each_band(&Threads::new(2), &mut data, 5, 3, &|y0, band| {
            for (i, row) in band.chunks_mut(5).enumerate() {
                row.fill((y0 + i) as u32 + 1);
            }
        })
        .unwrap();
        let rows: Vec<u32> = data.chunks(5).map(|r| r[0]).collect();
        assert_eq!(rows, vec![1, 2, 3, 4, 5, 6, 7]);
    }
}
