//! Kernels that run on the host's pool and, without a host, in benchmarks
//! and tests.
//!
//! Operators parallelize through [`RunContext::parallel_for`]; kernels that
//! should also run without a host are written against the small
//! [`Parallel`] trait instead, which the context implements, as do
//! [`Serial`] (a plain loop) and [`Threads`] (scoped OS threads, for
//! benchmarks). Every kernel fixes its own chunking, so results never depend
//! on the thread count or on the implementation used.
//!
//! Most kernels write their output in bands of rows: [`for_each_band`]
//! (one image), [`for_each_band2`] (two images cut at the same rows) and
//! [`for_each_chunk`] (a packed buffer of the plugin's own) hand each task
//! exclusive access to its band, in safe code, whatever the driver.

use crate::image::{ImageMut, Pixel};
use crate::{OpError, RunContext};
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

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

/// Work items that each task takes exclusively: item `i` is locked only by
/// the task that runs item `i`, so no lock is ever contended.
struct Slots<X>(Vec<Mutex<X>>);

impl<X: Send> Slots<X> {
    fn new(items: impl IntoIterator<Item = X>) -> Self {
        Slots(items.into_iter().map(Mutex::new).collect())
    }

    /// Runs `f(i, item)` for every item, spread by `par`.
    fn run<P: Parallel + ?Sized>(&self, par: &P, f: impl Fn(usize, &mut X) + Sync) -> Result<(), OpError> {
        par.for_each(self.0.len(), 1, &|range| {
            for i in range {
                // A poisoned lock means another item panicked; its panic is
                // what the caller reports, so carry on with this item.
                let mut item = self.0[i].lock().unwrap_or_else(|e| e.into_inner());
                f(i, &mut item);
            }
        })
    }
}

/// Calls `f(first_row, band)` for every band of `band_rows` consecutive rows
/// of `img` (the last band may be shorter), possibly in parallel, each band
/// writable by its own task only. The bands depend on `band_rows` alone, so
/// a kernel whose bands are independent gives the same result on any
/// driver. Panics when `band_rows` is 0.
pub fn for_each_band<T, P, F>(
    par: &P,
    img: &mut ImageMut<'_, T>,
    band_rows: usize,
    f: F,
) -> Result<(), OpError>
where
    T: Pixel,
    P: Parallel + ?Sized,
    F: Fn(usize, &mut ImageMut<'_, T>) + Sync,
{
    Slots::new(img.bands_mut(band_rows)).run(par, |i, band| f(i * band_rows, band))
}

/// [`for_each_band`] over two images of the same height cut at the same
/// rows: `f(first_row, band_of_a, band_of_b)`. Panics when the heights
/// differ or `band_rows` is 0.
pub fn for_each_band2<A, B, P, F>(
    par: &P,
    a: &mut ImageMut<'_, A>,
    b: &mut ImageMut<'_, B>,
    band_rows: usize,
    f: F,
) -> Result<(), OpError>
where
    A: Pixel,
    B: Pixel,
    P: Parallel + ?Sized,
    F: Fn(usize, &mut ImageMut<'_, A>, &mut ImageMut<'_, B>) + Sync,
{
    assert_eq!(a.height(), b.height(), "the two images have different heights");
    let pairs = a.bands_mut(band_rows).into_iter().zip(b.bands_mut(band_rows));
    Slots::new(pairs).run(par, |i, (x, y)| f(i * band_rows, x, y))
}

/// Calls `f(index, chunk)` for every chunk of `chunk_len` consecutive items
/// of `data` (the last may be shorter), like [`slice::chunks_mut`], possibly
/// in parallel: for a plugin's own packed buffers (a band of rows of
/// `width` items is a chunk of `width * rows`). Panics when `chunk_len` is 0.
pub fn for_each_chunk<T, P, F>(par: &P, data: &mut [T], chunk_len: usize, f: F) -> Result<(), OpError>
where
    T: Send,
    P: Parallel + ?Sized,
    F: Fn(usize, &mut [T]) + Sync,
{
    assert!(chunk_len > 0, "a chunk needs at least one item");
    Slots::new(data.chunks_mut(chunk_len)).run(par, |i, chunk| f(i, chunk))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Image;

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

    /// Runs chunks last to first: results must not depend on the order.
    struct Reverse;

    impl Parallel for Reverse {
        fn for_each(&self, n: usize, grain: usize, f: &(dyn Fn(Range<usize>) + Sync)) -> Result<(), OpError> {
            let chunks: Vec<_> = (0..n)
                .step_by(grain.max(1))
                .map(|b| b..n.min(b + grain.max(1)))
                .collect();
            chunks.into_iter().rev().for_each(f);
            Ok(())
        }
    }

    #[test]
    fn bands_cover_every_row_once_on_every_driver() {
        for par in [&Serial as &dyn Parallel, &Threads::new(3), &Reverse] {
            // A padded buffer: stride 7 for 5 columns; the padding must survive.
            let mut buf = vec![99u16; 7 * 10];
            let mut img = ImageMut::from_slice(&mut buf, 5, 10, 7);
            let firsts = Mutex::new(Vec::new());
            for_each_band(par, &mut img, 4, |y0, band| {
                firsts.lock().unwrap().push((y0, band.height()));
                for y in 0..band.height() {
                    band.row_mut(y).fill((y0 + y) as u16);
                }
            })
            .unwrap();
            let mut firsts = firsts.into_inner().unwrap();
            firsts.sort_unstable();
            assert_eq!(firsts, vec![(0, 4), (4, 4), (8, 2)]);
            assert_eq!(img.as_view().to_image(), Image::from_fn(5, 10, |_, y| y as u16));
            assert!((0..10).all(|y| buf[y * 7 + 5..y * 7 + 7].iter().all(|&v| v == 99)));
        }
    }

    #[test]
    fn paired_bands_are_cut_at_the_same_rows() {
        let mut a = Image::<u8>::new(3, 7);
        let mut b = Image::<f32>::new(2, 7);
        for_each_band2(
            &Threads::new(2),
            &mut a.view_mut(),
            &mut b.view_mut(),
            3,
            |y0, x, y| {
                assert_eq!(x.height(), y.height());
                for r in 0..x.height() {
                    x.row_mut(r).fill((y0 + r) as u8);
                    y.row_mut(r).fill((y0 + r) as f32 * 0.5);
                }
            },
        )
        .unwrap();
        assert_eq!(a, Image::from_fn(3, 7, |_, y| y as u8));
        assert_eq!(b, Image::from_fn(2, 7, |_, y| y as f32 * 0.5));
    }

    #[test]
    fn chunks_cover_every_item_once() {
        let mut data = vec![0u32; 7 * 5];
        for_each_chunk(&Threads::new(2), &mut data, 5 * 3, |i, chunk| {
            for (k, row) in chunk.chunks_mut(5).enumerate() {
                row.fill((i * 3 + k) as u32 + 1);
            }
        })
        .unwrap();
        let rows: Vec<u32> = data.chunks(5).map(|r| r[0]).collect();
        assert_eq!(rows, vec![1, 2, 3, 4, 5, 6, 7]);
    }
}
