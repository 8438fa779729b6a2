//! Values on pipeline edges, owned by the host.
//!
//! Images live in host-allocated, 64-byte-aligned buffers whose rows are
//! padded to 64 bytes: plugins write into them through the ABI and read them
//! as borrowed views, and no buffer is ever freed by a plugin's allocator.
//! Values are reference-counted so that an intermediate is freed as soon as
//! its last consumer has run; a freed buffer goes back to the host's
//! [`crate::pool`] for the next image of its size class.

use crate::pool::{Block, BufferPool};
use mmpipe_plugin_api::abi::RawImage;
use mmpipe_plugin_api::{AnyImage, ImageView, OwnedImage, PixelFormat, Value};
use std::mem::ManuallyDrop;
use std::sync::Arc;

/// Alignment of image buffers and of their row strides, in bytes.
pub const ROW_ALIGN: usize = crate::pool::ALIGN;

/// A zero-initialised, aligned byte buffer.
///
/// Large buffers come from a [`BufferPool`] (the process's pool unless
/// told otherwise) and go back to it when dropped, so the next image of
/// the same size class reuses the memory instead of faulting in new pages.
pub struct AlignedBuf {
    block: ManuallyDrop<Block>,
    len: usize,
    /// The pool the block goes back to, when it is a pooled size.
    home: Option<&'static BufferPool>,
}

impl AlignedBuf {
    /// `len` zero bytes from the process's pool; `None` when the
    /// allocation fails.
    pub fn zeroed(len: usize) -> Option<Self> {
        Self::zeroed_in(BufferPool::global(), len)
    }

    /// `len` zero bytes from `pool`; `None` when the allocation fails.
    pub fn zeroed_in(pool: &'static BufferPool, len: usize) -> Option<Self> {
        Self::take_in(pool, len, true)
    }

    /// `len` bytes from `pool` whose values are unspecified (zeros, or the
    /// bytes of a buffer freed earlier), for a caller that overwrites them.
    pub fn for_overwrite_in(pool: &'static BufferPool, len: usize) -> Option<Self> {
        Self::take_in(pool, len, false)
    }

    fn take_in(pool: &'static BufferPool, len: usize, clear: bool) -> Option<Self> {
        let (block, pooled) = pool.take_with(len, clear)?;
        Some(AlignedBuf {
            block: ManuallyDrop::new(block),
            len,
            home: pooled.then_some(pool),
        })
    }

    /// The bytes.
    pub fn as_slice(&self) -> &[u8] {
        self.block.bytes(self.len)
    }

    /// The bytes, writable.
    pub fn as_mut_slice(&mut self) -> &mut [u8] {
        self.block.bytes_mut(self.len)
    }

    pub(crate) fn as_mut_ptr(&mut self) -> *mut u8 {
        self.block.as_ptr()
    }
}

impl Drop for AlignedBuf {
    fn drop(&mut self) {
        // SAFETY: `block` is never used again after this.
        let block = unsafe { ManuallyDrop::take(&mut self.block) };
        match self.home {
            Some(pool) => pool.give(block),
            None => drop(block),
        }
    }
}

impl std::fmt::Debug for AlignedBuf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "AlignedBuf({} bytes)", self.len)
    }
}

/// A host-owned image.
#[derive(Debug)]
pub struct HostImage {
    format: PixelFormat,
    width: usize,
    height: usize,
    stride: usize,
    buf: AlignedBuf,
}

impl HostImage {
    /// Allocates a zeroed image (reusing a freed buffer of the process's
    /// pool when one fits); `None` when memory is exhausted or the size
    /// overflows.
    pub fn zeroed(format: PixelFormat, width: usize, height: usize) -> Option<Self> {
        Self::zeroed_in(BufferPool::global(), format, width, height)
    }

    /// An image whose pixels are unspecified (zeros, or an earlier image's
    /// pixels): for an output the operator writes whole.
    pub fn for_overwrite(format: PixelFormat, width: usize, height: usize) -> Option<Self> {
        Self::new_in(BufferPool::global(), format, width, height, false)
    }

    /// [`HostImage::zeroed`] drawing from `pool`.
    pub fn zeroed_in(
        pool: &'static BufferPool,
        format: PixelFormat,
        width: usize,
        height: usize,
    ) -> Option<Self> {
        Self::new_in(pool, format, width, height, true)
    }

    fn new_in(
        pool: &'static BufferPool,
        format: PixelFormat,
        width: usize,
        height: usize,
        clear: bool,
    ) -> Option<Self> {
        let row = width.checked_mul(format.bytes_per_pixel())?;
        let stride = row.checked_add(ROW_ALIGN - 1)? / ROW_ALIGN * ROW_ALIGN;
        let len = stride.checked_mul(height)?;
        Some(HostImage {
            format,
            width,
            height,
            stride,
            buf: AlignedBuf::take_in(pool, len, clear)?,
        })
    }

    /// Copies an owned image in.
    pub fn from_owned(img: &OwnedImage) -> Option<Self> {
        let view = img.view();
        let mut out = Self::zeroed(img.format(), view.width(), view.height())?;
        let row_bytes = view.width() * img.format().bytes_per_pixel();
        for y in 0..view.height() {
            let src: &[u8] = match &view {
                AnyImage::Gray8(v) => v.row(y),
                AnyImage::Gray16(v) => bytes_of(v.row(y)),
                AnyImage::GrayF32(v) => bytes_of(v.row(y)),
            };
            let start = y * out.stride;
            out.buf.as_mut_slice()[start..start + row_bytes].copy_from_slice(src);
        }
        Some(out)
    }

    /// Bytes from the start of one row to the start of the next: the row's
    /// pixels, then padding to a multiple of 64. For programs that show
    /// the pixels in place (a numpy array over the buffer, say).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The bytes of row `y` (width × bytes per pixel, native byte order),
    /// for programs that copy pixels in from their own arrays.
    pub fn row_bytes_mut(&mut self, y: usize) -> &mut [u8] {
        assert!(y < self.height, "row {y} of a {}-row image", self.height);
        let len = self.width * self.format.bytes_per_pixel();
        let start = y * self.stride;
        &mut self.buf.as_mut_slice()[start..start + len]
    }

    /// The bytes of row `y` (width × bytes per pixel, native byte order).
    pub fn row_bytes(&self, y: usize) -> &[u8] {
        assert!(y < self.height, "row {y} of a {}-row image", self.height);
        let len = self.width * self.format.bytes_per_pixel();
        let start = y * self.stride;
        &self.buf.as_slice()[start..start + len]
    }

    /// Pixel format.
    pub fn format(&self) -> PixelFormat {
        self.format
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bytes in the buffer.
    pub fn byte_len(&self) -> usize {
        self.buf.len
    }

    /// The descriptor handed to plugins.
    pub(crate) fn raw(&mut self) -> RawImage {
        RawImage {
            format: self.format.code(),
            width: self.width as u32,
            height: self.height as u32,
            reserved: 0,
            stride: self.stride,
            data: self.buf.as_mut_ptr(),
        }
    }

    /// A read-only descriptor (plugins must not write through it).
    pub(crate) fn raw_readonly(&self) -> RawImage {
        RawImage {
            format: self.format.code(),
            width: self.width as u32,
            height: self.height as u32,
            reserved: 0,
            stride: self.stride,
            data: self.buf.as_slice().as_ptr() as *mut u8,
        }
    }

    /// A typed view.
    pub fn view(&self) -> AnyImage<'_> {
        let bytes = self.buf.as_slice();
        match self.format {
            PixelFormat::Gray8 => {
                AnyImage::Gray8(ImageView::new(bytes, self.width, self.height, self.stride))
            }
            PixelFormat::Gray16 => AnyImage::Gray16(ImageView::new(
                cast_slice(bytes),
                self.width,
                self.height,
                self.stride / 2,
            )),
            PixelFormat::GrayF32 => AnyImage::GrayF32(ImageView::new(
                cast_slice(bytes),
                self.width,
                self.height,
                self.stride / 4,
            )),
        }
    }

    /// Copies into a packed owned image.
    pub fn to_owned_image(&self) -> OwnedImage {
        match self.view() {
            AnyImage::Gray8(v) => OwnedImage::Gray8(v.to_image()),
            AnyImage::Gray16(v) => OwnedImage::Gray16(v.to_image()),
            AnyImage::GrayF32(v) => OwnedImage::GrayF32(v.to_image()),
        }
    }
}

fn bytes_of<T: mmpipe_plugin_api::Pixel>(px: &[T]) -> &[u8] {
    // SAFETY: pixel types are plain numbers without padding; any initialised
    // value is a valid sequence of bytes.
    unsafe { std::slice::from_raw_parts(px.as_ptr() as *const u8, std::mem::size_of_val(px)) }
}

fn cast_slice<T: mmpipe_plugin_api::Pixel>(bytes: &[u8]) -> &[T] {
    let size = std::mem::size_of::<T>();
    assert_eq!(
        bytes.as_ptr() as usize % std::mem::align_of::<T>(),
        0,
        "buffer is aligned"
    );
    // SAFETY: the buffer is 64-byte aligned (checked above for `T`), and
    // every bit pattern is a valid u16 or f32.
    unsafe { std::slice::from_raw_parts(bytes.as_ptr() as *const T, bytes.len() / size) }
}

/// A value on an edge.
#[derive(Debug, Clone)]
pub enum Data {
    /// An image.
    Image(Arc<HostImage>),
    /// A scalar.
    Scalar(f64),
    /// A path or table.
    Value(Arc<Value>),
}

impl Data {
    /// What kind of value it is, for messages.
    pub fn describe(&self) -> String {
        match self {
            Data::Image(img) => format!("{} {}x{} image", img.format(), img.width(), img.height()),
            Data::Scalar(v) => format!("scalar {v}"),
            Data::Value(_) => "data".to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmpipe_plugin_api::Image;

    #[test]
    fn rows_are_padded_and_aligned() {
        let img = HostImage::zeroed(PixelFormat::GrayF32, 3, 2).unwrap();
        assert_eq!(img.stride, 64);
        assert_eq!(img.buf.as_slice().as_ptr() as usize % ROW_ALIGN, 0);
    }

    #[test]
    fn owned_round_trip() {
        let owned = OwnedImage::GrayF32(Image::from_vec(3, 2, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.5]));
        let host = HostImage::from_owned(&owned).unwrap();
        assert_eq!(host.to_owned_image(), owned);
    }

    #[test]
    fn a_freed_image_buffer_is_reused_zeroed() {
        let pool: &'static BufferPool = Box::leak(Box::new(BufferPool::new(1 << 24)));
        let mut a = HostImage::zeroed_in(pool, PixelFormat::Gray8, 300, 200).unwrap();
        let ptr = a.raw().data;
        a.buf.as_mut_slice().fill(7);
        drop(a);
        let b = HostImage::zeroed_in(pool, PixelFormat::Gray8, 300, 200).unwrap();
        assert_eq!(b.raw_readonly().data, ptr, "same memory");
        assert!(b.buf.as_slice().iter().all(|&x| x == 0), "cleared");
        assert_eq!(b.byte_len(), 320 * 200);
        let s = pool.stats();
        assert_eq!((s.allocated, s.reused), (1, 1));
        drop(b);
        assert_eq!(pool.stats().idle_buffers, 1);
    }

    #[test]
    fn absurd_sizes_fail_cleanly() {
        assert!(HostImage::zeroed(PixelFormat::GrayF32, usize::MAX / 2, 3).is_none());
    }
}
