//! Kernels that run on the host's pool and, without a host, in benchmarks
//! and tests.
//!
//! Operators parallelize through [`RunContext::parallel_for`]; kernels that
//! should also run without a host are written against the small
//! [`Parallel`] trait instead, which the context implements, as do
//! [`Serial`] (a plain loop) and [`Threads`] (scoped OS threads, for
//! benchmarks). Every kernel fixes its own chunking, so results never depend
//! on the thread count or on the implementation used.

use crate::{OpError, RunContext};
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
}
