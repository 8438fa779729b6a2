//! Typed views of the images an operator reads and writes.
//!
//! Images cross the ABI as [`RawImage`] descriptors (pointer, size, byte
//! stride, format). Inside an operator they are typed row views: kernels work
//! on row slices, never on per-pixel getters, and always honour the stride
//! (rows may be padded).

use crate::abi::RawImage;
use crate::schema::PixelFormat;

mod sealed {
    /// Only this crate implements [`super::Pixel`].
    pub trait Sealed {}
    impl Sealed for u8 {}
    impl Sealed for u16 {}
    impl Sealed for f32 {}
}

/// A pixel type of an edge image: `u8` (`gray8`), `u16` (`gray16`) or `f32`
/// (`grayf32`).
///
/// The trait is sealed: image views compute row strides from
/// `size_of::<T>()`, so a pixel type whose size differed from its format's
/// would let safe code write past the rows the host allocated. The three
/// implementations are checked at compile time (`size_of::<T>()` equals
/// [`PixelFormat::bytes_per_pixel`]), and no other crate can add one:
///
/// ```compile_fail
/// use mmpipe_plugin_api::{Pixel, PixelFormat};
/// #[derive(Clone, Copy, Default, PartialEq, PartialOrd, Debug)]
/// struct Wide(u64);
/// impl Pixel for Wide {
///     const FORMAT: PixelFormat = PixelFormat::Gray8;
/// }
/// ```
///
/// (The same type without that `impl` compiles: the seal is the only
/// reason the block above fails.)
///
/// ```
/// #[derive(Clone, Copy, Default, PartialEq, PartialOrd, Debug)]
/// struct Wide(u64);
/// ```
pub trait Pixel:
    sealed::Sealed + Copy + Default + PartialOrd + Send + Sync + std::fmt::Debug + 'static
{
    /// The matching format.
    const FORMAT: PixelFormat;
}

macro_rules! pixel {
    ($t:ty, $format:expr) => {
        impl Pixel for $t {
            const FORMAT: PixelFormat = $format;
        }
        const _: () = assert!(std::mem::size_of::<$t>() == $format.bytes_per_pixel());
        const _: () = assert!(std::mem::align_of::<$t>() <= $format.bytes_per_pixel());
    };
}

pixel!(u8, PixelFormat::Gray8);
pixel!(u16, PixelFormat::Gray16);
pixel!(f32, PixelFormat::GrayF32);

/// A read-only image view: `height` rows of `width` pixels, `stride` pixels
/// apart.
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a, T> {
    data: &'a [T],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a, T: Pixel> ImageView<'a, T> {
    /// A view of a packed or padded buffer. Panics when the buffer is too
    /// short for `height` rows of `stride` pixels (the last row needs only
    /// `width`).
    pub fn new(data: &'a [T], width: usize, height: usize, stride: usize) -> Self {
        assert!(stride >= width, "stride {stride} is smaller than width {width}");
        let needed = if height == 0 {
            0
        } else {
            (height - 1) * stride + width
        };
        assert!(
            data.len() >= needed,
            "buffer of {} pixels is too short for {width}x{height}",
            data.len()
        );
        ImageView {
            data,
            width,
            height,
            stride,
        }
    }

    /// A view of a raw descriptor.
    ///
    /// # Safety
    /// `raw` must describe a live buffer of `T` pixels, readable for `'a`,
    /// with `stride` a multiple of `size_of::<T>()` and data aligned for `T`.
    pub unsafe fn from_raw(raw: &RawImage) -> Self {
        let bpp = std::mem::size_of::<T>();
        let width = raw.width as usize;
        let height = raw.height as usize;
        let stride = raw.stride / bpp;
        let len = if height == 0 || width == 0 {
            0
        } else {
            (height - 1) * stride + width
        };
        let data = if len == 0 {
            &[][..]
        } else {
            // SAFETY: the caller guarantees the buffer holds these pixels and is aligned.
            unsafe { std::slice::from_raw_parts(raw.data as *const T, len) }
        };
        ImageView {
            data,
            width,
            height,
            stride,
        }
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Pixels from one row to the next.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Row `y`, exactly `width` pixels.
    #[inline]
    pub fn row(&self, y: usize) -> &'a [T] {
        let start = y * self.stride;
        &self.data[start..start + self.width]
    }

    /// The pixel at column `x`, row `y`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> T {
        self.row(y)[x]
    }

    /// Iterates over the rows.
    pub fn rows(&self) -> impl Iterator<Item = &'a [T]> + '_ {
        (0..self.height).map(move |y| self.row(y))
    }

    /// Copies the pixels into a packed owned image.
    pub fn to_image(&self) -> Image<T> {
        let mut data = Vec::with_capacity(self.width * self.height);
        for row in self.rows() {
            data.extend_from_slice(row);
        }
        Image {
            width: self.width,
            height: self.height,
            data,
        }
    }
}

/// A writable image view (an operator's output, or an owned image).
#[derive(Debug)]
pub struct ImageMut<'a, T> {
    ptr: *mut T,
    width: usize,
    height: usize,
    stride: usize,
    _borrow: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: an `ImageMut` is a unique borrow of its pixels (like `&mut [T]`),
// and `T: Pixel` is `Send + Sync`.
unsafe impl<T: Pixel> Send for ImageMut<'_, T> {}
// SAFETY: shared access only reads through `&self` methods (like `&[T]`).
unsafe impl<T: Pixel> Sync for ImageMut<'_, T> {}

impl<'a, T: Pixel> ImageMut<'a, T> {
    /// A writable view of a raw descriptor.
    ///
    /// # Safety
    /// `raw` must describe a live, writable buffer of `T` pixels that nothing
    /// else accesses during `'a`, with `stride` a multiple of
    /// `size_of::<T>()` and data aligned for `T`.
    pub unsafe fn from_raw(raw: &RawImage) -> Self {
        ImageMut {
            ptr: raw.data as *mut T,
            width: raw.width as usize,
            height: raw.height as usize,
            stride: raw.stride / std::mem::size_of::<T>(),
            _borrow: std::marker::PhantomData,
        }
    }

    /// A writable view of a mutable slice.
    pub fn from_slice(data: &'a mut [T], width: usize, height: usize, stride: usize) -> Self {
        assert!(stride >= width, "stride {stride} is smaller than width {width}");
        let needed = if height == 0 {
            0
        } else {
            (height - 1) * stride + width
        };
        assert!(data.len() >= needed, "buffer too short");
        ImageMut {
            ptr: data.as_mut_ptr(),
            width,
            height,
            stride,
            _borrow: std::marker::PhantomData,
        }
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row `y` for writing.
    #[inline]
    pub fn row_mut(&mut self, y: usize) -> &mut [T] {
        assert!(y < self.height, "row {y} out of {} rows", self.height);
        // SAFETY: row `y` lies inside the buffer (checked at construction),
        // and `&mut self` makes this the only live access.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(y * self.stride), self.width) }
    }

    /// Row `y` for reading.
    #[inline]
    pub fn row(&self, y: usize) -> &[T] {
        assert!(y < self.height, "row {y} out of {} rows", self.height);
        // SAFETY: as in `row_mut`; `&self` allows only shared reads.
        unsafe { std::slice::from_raw_parts(self.ptr.add(y * self.stride), self.width) }
    }

    /// A read-only view of the same pixels.
    pub fn as_view(&self) -> ImageView<'_, T> {
        let len = if self.height == 0 || self.width == 0 {
            0
        } else {
            (self.height - 1) * self.stride + self.width
        };
        let data = if len == 0 {
            &[][..]
        } else {
            // SAFETY: the buffer holds `len` pixels; `&self` allows only shared reads.
            unsafe { std::slice::from_raw_parts(self.ptr, len) }
        };
        ImageView {
            data,
            width: self.width,
            height: self.height,
            stride: self.stride,
        }
    }

    /// Splits the image into disjoint writable bands of `band_rows`
    /// consecutive rows (the last band may be shorter), top to bottom, like
    /// [`slice::chunks_mut`]. For kernels that carry state from one row to
    /// the next (a sliding window over rows), which [`ImageMut::par_rows`]
    /// cannot express: hand the bands to [`crate::RunContext::parallel_for`]
    /// tasks, one band per task. Panics when `band_rows` is 0.
    pub fn bands_mut(&mut self, band_rows: usize) -> Vec<ImageMut<'_, T>> {
        assert!(band_rows > 0, "a band needs at least one row");
        (0..self.height)
            .step_by(band_rows)
            .map(|y0| ImageMut {
                // Row `y0` of this buffer. The bands cover disjoint row
                // ranges and borrow `self` mutably, so each is the only
                // access to its rows, as `row_mut` requires.
                ptr: self.ptr.wrapping_add(y0 * self.stride),
                width: self.width,
                height: band_rows.min(self.height - y0),
                stride: self.stride,
                _borrow: std::marker::PhantomData,
            })
            .collect()
    }

    /// Calls `f(y, row)` for every row, spreading bands of rows over the
    /// host's pool (see [`crate::parallel::for_each_band`] for kernels that
    /// carry state from one row to the next).
    pub fn par_rows<F>(&mut self, ctx: &crate::RunContext<'_>, f: F) -> Result<(), crate::OpError>
    where
        F: Fn(usize, &mut [T]) + Sync,
    {
        if self.height == 0 {
            return Ok(());
        }
        let band_rows = (16 * 1024 / self.width.max(1)).clamp(1, 64);
        crate::parallel::for_each_band(ctx, self, band_rows, |y0, band| {
            for y in 0..band.height() {
                f(y0 + y, band.row_mut(y));
            }
        })
    }
}

/// An owned, packed image (stride = width), for temporaries and tests.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

impl<T: Pixel> Image<T> {
    /// A zero-filled image.
    pub fn new(width: usize, height: usize) -> Self {
        Image {
            width,
            height,
            data: vec![T::default(); width * height],
        }
    }

    /// An image from packed row-major pixels.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Self {
        assert_eq!(
            data.len(),
            width * height,
            "pixel count does not match {width}x{height}"
        );
        Image { width, height, data }
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, f: impl Fn(usize, usize) -> T) -> Self {
        let data = (0..width * height).map(|i| f(i % width, i / width)).collect();
        Image { width, height, data }
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Packed pixels.
    pub fn pixels(&self) -> &[T] {
        &self.data
    }

    /// Packed pixels for writing.
    pub fn pixels_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// The pixel at `(x, y)`.
    pub fn get(&self, x: usize, y: usize) -> T {
        self.data[y * self.width + x]
    }

    /// A read-only view.
    pub fn view(&self) -> ImageView<'_, T> {
        ImageView::new(&self.data, self.width, self.height, self.width)
    }

    /// A writable view.
    pub fn view_mut(&mut self) -> ImageMut<'_, T> {
        let (w, h) = (self.width, self.height);
        ImageMut::from_slice(&mut self.data, w, h, w)
    }

    /// Consumes the image into its packed pixels.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }
}

/// An input image of any format.
#[derive(Debug, Clone, Copy)]
pub enum AnyImage<'a> {
    /// 8-bit grey.
    Gray8(ImageView<'a, u8>),
    /// 16-bit grey.
    Gray16(ImageView<'a, u16>),
    /// 32-bit float grey.
    GrayF32(ImageView<'a, f32>),
}

impl AnyImage<'_> {
    /// The pixel format.
    pub fn format(&self) -> PixelFormat {
        match self {
            AnyImage::Gray8(_) => PixelFormat::Gray8,
            AnyImage::Gray16(_) => PixelFormat::Gray16,
            AnyImage::GrayF32(_) => PixelFormat::GrayF32,
        }
    }

    /// Columns.
    pub fn width(&self) -> usize {
        match self {
            AnyImage::Gray8(v) => v.width(),
            AnyImage::Gray16(v) => v.width(),
            AnyImage::GrayF32(v) => v.width(),
        }
    }

    /// Rows.
    pub fn height(&self) -> usize {
        match self {
            AnyImage::Gray8(v) => v.height(),
            AnyImage::Gray16(v) => v.height(),
            AnyImage::GrayF32(v) => v.height(),
        }
    }

    /// Copies the image into a packed `f32` image (grey levels unchanged).
    pub fn to_f32(&self) -> Image<f32> {
        let (w, h) = (self.width(), self.height());
        let mut out = Vec::with_capacity(w * h);
        match self {
            AnyImage::Gray8(v) => v.rows().for_each(|r| out.extend(r.iter().map(|&p| f32::from(p)))),
            AnyImage::Gray16(v) => v.rows().for_each(|r| out.extend(r.iter().map(|&p| f32::from(p)))),
            AnyImage::GrayF32(v) => v.rows().for_each(|r| out.extend_from_slice(r)),
        }
        Image::from_vec(w, h, out)
    }
}

/// An owned image of any format (test inputs and outputs).
#[derive(Debug, Clone, PartialEq)]
pub enum OwnedImage {
    /// 8-bit grey.
    Gray8(Image<u8>),
    /// 16-bit grey.
    Gray16(Image<u16>),
    /// 32-bit float grey.
    GrayF32(Image<f32>),
}

impl OwnedImage {
    /// The pixel format.
    pub fn format(&self) -> PixelFormat {
        match self {
            OwnedImage::Gray8(_) => PixelFormat::Gray8,
            OwnedImage::Gray16(_) => PixelFormat::Gray16,
            OwnedImage::GrayF32(_) => PixelFormat::GrayF32,
        }
    }

    /// A borrowed view.
    pub fn view(&self) -> AnyImage<'_> {
        match self {
            OwnedImage::Gray8(i) => AnyImage::Gray8(i.view()),
            OwnedImage::Gray16(i) => AnyImage::Gray16(i.view()),
            OwnedImage::GrayF32(i) => AnyImage::GrayF32(i.view()),
        }
    }

    /// The 8-bit image, if it is one.
    pub fn as_gray8(&self) -> Option<&Image<u8>> {
        match self {
            OwnedImage::Gray8(i) => Some(i),
            _ => None,
        }
    }

    /// The float image, if it is one.
    pub fn as_grayf32(&self) -> Option<&Image<f32>> {
        match self {
            OwnedImage::GrayF32(i) => Some(i),
            _ => None,
        }
    }
}

impl From<Image<u8>> for OwnedImage {
    fn from(i: Image<u8>) -> Self {
        OwnedImage::Gray8(i)
    }
}
impl From<Image<u16>> for OwnedImage {
    fn from(i: Image<u16>) -> Self {
        OwnedImage::Gray16(i)
    }
}
impl From<Image<f32>> for OwnedImage {
    fn from(i: Image<f32>) -> Self {
        OwnedImage::GrayF32(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_rows_are_respected() {
        // 2x2 image in a buffer with stride 3; the padding holds 99.
        let data = [1u8, 2, 99, 3, 4];
        let v = ImageView::new(&data, 2, 2, 3);
        assert_eq!(v.row(1), &[3, 4]);
        assert_eq!(v.to_image().pixels(), &[1, 2, 3, 4]);
    }

    #[test]
    fn bands_cover_every_row_once() {
        // 3x5 image with stride 4; the padding holds 99 and must survive.
        let mut data = vec![99u8; 4 * 4 + 3];
        let mut img = ImageMut::from_slice(&mut data, 3, 5, 4);
        let bands = img.bands_mut(2);
        assert_eq!(bands.iter().map(|b| b.height()).collect::<Vec<_>>(), [2, 2, 1]);
        for (i, mut band) in bands.into_iter().enumerate() {
            for y in 0..band.height() {
                band.row_mut(y).fill((i * 2 + y) as u8);
            }
        }
        let v = img.as_view();
        assert_eq!(
            v.to_image().pixels(),
            &[0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4]
        );
        assert!(data[3..16].iter().step_by(4).all(|&p| p == 99));
        let mut empty: Vec<u8> = Vec::new();
        assert!(ImageMut::from_slice(&mut empty, 0, 0, 0).bands_mut(3).is_empty());
    }

    #[test]
    #[should_panic(expected = "too short")]
    fn short_buffers_are_refused() {
        let data = [0u8; 3];
        let _ = ImageView::new(&data, 2, 2, 2);
    }
}
