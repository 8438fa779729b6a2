//! How the kernels spread work over threads: the plugin API's
//! [`Parallel`] trait, implemented by the host context, [`Serial`] and
//! [`Threads`]. Every kernel fixes its own chunking (bands of rows whose size
//! depends only on the image size), and every chunk writes only its own
//! rows, so results never depend on the thread count.

pub use mmpipe_plugin_api::parallel::{Parallel, Serial, Threads};
use mmpipe_plugin_api::OpError;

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
