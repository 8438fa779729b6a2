//! Disjoint bands of output rows for kernels that carry state from one row
//! to the next (the running column sums of `variance`).
//!
//! [`ImageMut::par_rows`] hands out one row per call, which suits
//! per-row kernels like `gaussian` but would force a sliding-window kernel
//! to rebuild its state for every row. Here the image is cut into bands of
//! a fixed height, chosen by the kernel from the image and window sizes
//! only (never from the thread count, so a band's result is the same on any
//! pool), and each band gets exclusive access to its own rows.

use mmpipe_plugin_api::{ImageMut, OpError, Pixel, RunContext};
use std::ops::Range;

/// The start of one output row.
#[derive(Clone, Copy)]
struct RowStart<T>(*mut T);

// SAFETY: the pointers are only turned into slices by `BandRows::row`, for
// rows of the band that owns them; bands are disjoint, so no two threads
// ever touch the same row.
unsafe impl<T: Send> Send for RowStart<T> {}
// SAFETY: as above; sharing the table only shares the addresses.
unsafe impl<T: Send> Sync for RowStart<T> {}

/// Write access to the rows of one band.
pub struct BandRows<'a, T> {
    starts: &'a [RowStart<T>],
    width: usize,
    range: Range<usize>,
}

impl<T> std::fmt::Debug for BandRows<'_, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BandRows").field("rows", &self.range).finish()
    }
}

impl<T: Pixel> BandRows<'_, T> {
    /// Row `y` of this band for writing. Panics outside the band.
    pub fn row(&mut self, y: usize) -> &mut [T] {
        assert!(
            self.range.contains(&y),
            "row {y} is outside band {:?}",
            self.range
        );
        // SAFETY: `y` is a row of the image (the table has one entry per
        // row) that belongs to this band only, and `&mut self` allows one
        // live slice of the band at a time; the image stays mutably
        // borrowed by `for_each_band` for the whole call.
        unsafe { std::slice::from_raw_parts_mut(self.starts[y].0, self.width) }
    }
}

/// How bands are run: on the host's pool or in a plain loop.
pub trait BandDriver {
    /// Calls `f(rows, band)` for consecutive bands of `band_height` rows
    /// (the last one shorter) covering `img`.
    fn for_each_band<T, F>(&self, img: &mut ImageMut<'_, T>, band_height: usize, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(Range<usize>, &mut BandRows<'_, T>) + Sync;
}

fn row_table<T: Pixel>(img: &mut ImageMut<'_, T>) -> Vec<RowStart<T>> {
    (0..img.height())
        .map(|y| RowStart(img.row_mut(y).as_mut_ptr()))
        .collect()
}

impl BandDriver for RunContext<'_> {
    fn for_each_band<T, F>(&self, img: &mut ImageMut<'_, T>, band_height: usize, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(Range<usize>, &mut BandRows<'_, T>) + Sync,
    {
        let starts = row_table(img);
        let width = img.width();
        self.parallel_for(img.height(), band_height.max(1), |range| {
            let mut rows = BandRows {
                starts: &starts,
                width,
                range: range.clone(),
            };
            f(range, &mut rows);
        })
    }
}

impl BandDriver for crate::kernels::Sequential {
    fn for_each_band<T, F>(&self, img: &mut ImageMut<'_, T>, band_height: usize, f: F) -> Result<(), OpError>
    where
        T: Pixel,
        F: Fn(Range<usize>, &mut BandRows<'_, T>) + Sync,
    {
        let starts = row_table(img);
        let (width, height) = (img.width(), img.height());
        let step = band_height.max(1);
        for begin in (0..height).step_by(step) {
            let range = begin..(begin + step).min(height);
            let mut rows = BandRows {
                starts: &starts,
                width,
                range: range.clone(),
            };
            f(range, &mut rows);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::Sequential;
    use mmpipe_plugin_api::Image;

    #[test]
    fn bands_cover_every_row_once() {
        let mut buf = vec![0u16; 7 * 10];
        let mut img = ImageMut::from_slice(&mut buf, 5, 10, 7);
        let seen = std::sync::Mutex::new(Vec::new());
        Sequential
            .for_each_band(&mut img, 4, |range, rows| {
                seen.lock().unwrap().push(range.clone());
                for y in range {
                    rows.row(y).fill(y as u16 + 1);
                }
            })
            .unwrap();
        assert_eq!(seen.into_inner().unwrap(), vec![0..4, 4..8, 8..10]);
        let img = img.as_view().to_image();
        assert_eq!(img, Image::from_fn(5, 10, |_, y| y as u16 + 1));
        // The padding between rows is untouched.
        assert!((0..10).all(|y| buf[y * 7 + 5..y * 7 + 7].iter().all(|&v| v == 0)));
    }

    #[test]
    #[should_panic(expected = "outside band")]
    fn rows_of_other_bands_are_refused() {
        let mut img = Image::<u8>::new(3, 6);
        let _ = Sequential.for_each_band(&mut img.view_mut(), 3, |range, rows| {
            rows.row(range.end % 6);
        });
    }
}
