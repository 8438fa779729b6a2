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

/// Memory of an image the embedding program owns (a numpy array, say),
/// read in place: never written, kept alive by `_owner` until dropped.
struct Borrowed {
    data: std::ptr::NonNull<u8>,
    len: usize,
    _owner: Box<dyn Send + Sync>,
}

// SAFETY: the memory is only ever read (every writing path refuses a
// borrowed image), and `_owner`, itself Send + Sync, keeps it alive: the
// pointer is as shareable as a `&[u8]` into it.
unsafe impl Send for Borrowed {}
// SAFETY: as above: shared access is read-only.
unsafe impl Sync for Borrowed {}

/// Where an image's pixels live.
enum Pixels {
    /// A host buffer (the pool's).
    Host(AlignedBuf),
    /// The embedding program's memory ([`HostImage::borrowed`]).
    Borrowed(Borrowed),
}

impl Pixels {
    fn as_slice(&self) -> &[u8] {
        match self {
            Pixels::Host(buf) => buf.as_slice(),
            // SAFETY: `HostImage::borrowed`'s caller guarantees `len`
            // readable bytes at `data` for as long as the owner lives.
            Pixels::Borrowed(b) => unsafe { std::slice::from_raw_parts(b.data.as_ptr(), b.len) },
        }
    }

    fn host(&mut self) -> &mut AlignedBuf {
        match self {
            Pixels::Host(buf) => buf,
            Pixels::Borrowed(_) => {
                panic!("an image borrowed from the embedding program is read-only")
            }
        }
    }

    fn as_mut_slice(&mut self) -> &mut [u8] {
        self.host().as_mut_slice()
    }

    fn len(&self) -> usize {
        match self {
            Pixels::Host(buf) => buf.len,
            Pixels::Borrowed(b) => b.len,
        }
    }
}

impl std::fmt::Debug for Pixels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Pixels::Host(buf) => buf.fmt(f),
            Pixels::Borrowed(b) => write!(f, "Borrowed({} bytes)", b.len),
        }
    }
}

/// Why memory cannot be shown as an image in place
/// ([`HostImage::borrowed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BorrowError {
    /// No pixels.
    #[error("the image is empty")]
    Empty,
    /// The row stride is not a multiple of the pixel size, or is shorter
    /// than a row.
    #[error("the row stride does not hold whole rows of whole pixels")]
    Stride,
    /// The first pixel is not aligned to the pixel size.
    #[error("the pixels are not aligned to the pixel size")]
    Misaligned,
}

/// A host image: in a host buffer, or borrowed from the embedding program.
#[derive(Debug)]
pub struct HostImage {
    format: PixelFormat,
    width: usize,
    height: usize,
    stride: usize,
    buf: Pixels,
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
            buf: Pixels::Host(AlignedBuf::take_in(pool, len, clear)?),
        })
    }

    /// An image over pixels the embedding program owns, read in place
    /// (the Python package shows a numpy array's memory to the operators
    /// this way, without a copy): `height` rows of `width` pixels of
    /// `format`, row `y` starting `y * stride` bytes after `data`. The
    /// image is read-only: writing to it (`row_bytes_mut`) panics, and
    /// the host only ever writes to the outputs it allocates. `owner`
    /// keeps the memory alive and is dropped with the image.
    ///
    /// # Safety
    /// The `(height - 1) * stride + width * bytes per pixel` bytes from
    /// `data` must stay readable, and unmodified, until `owner` is
    /// dropped (the image and every clone of the `Data` holding it).
    pub unsafe fn borrowed(
        format: PixelFormat,
        width: usize,
        height: usize,
        stride: usize,
        data: *const u8,
        owner: Box<dyn Send + Sync>,
    ) -> Result<Self, BorrowError> {
        let bpp = format.bytes_per_pixel();
        let data = std::ptr::NonNull::new(data as *mut u8).ok_or(BorrowError::Empty)?;
        if width == 0 || height == 0 {
            return Err(BorrowError::Empty);
        }
        let row = width.checked_mul(bpp).ok_or(BorrowError::Stride)?;
        if stride % bpp != 0 || stride < row {
            return Err(BorrowError::Stride);
        }
        if data.as_ptr() as usize % bpp != 0 {
            return Err(BorrowError::Misaligned);
        }
        let len = (height - 1)
            .checked_mul(stride)
            .and_then(|n| n.checked_add(row))
            .ok_or(BorrowError::Stride)?;
        Ok(HostImage {
            format,
            width,
            height,
            stride,
            buf: Pixels::Borrowed(Borrowed {
                data,
                len,
                _owner: owner,
            }),
        })
    }

    /// Whether the pixels are the embedding program's, read in place
    /// ([`HostImage::borrowed`]).
    pub fn is_borrowed(&self) -> bool {
        matches!(self.buf, Pixels::Borrowed(_))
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
    /// for programs that copy pixels in from their own arrays. Panics on a
    /// [borrowed](HostImage::borrowed) image, which is read-only.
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
        self.buf.len()
    }

    /// The descriptor handed to plugins.
    pub(crate) fn raw(&mut self) -> RawImage {
        RawImage {
            format: self.format.code(),
            width: self.width as u32,
            height: self.height as u32,
            reserved: 0,
            stride: self.stride,
            data: self.buf.host().as_mut_ptr(),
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
    fn a_borrowed_image_reads_the_owners_memory_in_place() {
        // 3 rows of 2 u16 pixels, rows 8 bytes apart (4 bytes of gap).
        let memory: Arc<Vec<u16>> = Arc::new(vec![1, 2, 99, 99, 3, 4, 99, 99, 5, 6]);
        let data = memory.as_ptr() as *const u8;
        // SAFETY: the Vec (kept alive by the owner, never written) holds
        // 2 * 8 + 4 = 20 bytes from `data`.
        let img =
            unsafe { HostImage::borrowed(PixelFormat::Gray16, 2, 3, 8, data, Box::new(memory.clone())) }
                .unwrap();
        assert!(img.is_borrowed());
        assert_eq!(img.byte_len(), 20);
        assert_eq!(img.raw_readonly().data as *const u8, data, "no copy");
        let OwnedImage::Gray16(owned) = img.to_owned_image() else {
            panic!("gray16")
        };
        assert_eq!(owned.pixels(), &[1, 2, 3, 4, 5, 6]);
        assert_eq!(Arc::strong_count(&memory), 2);
        drop(img);
        assert_eq!(Arc::strong_count(&memory), 1, "the owner goes with the image");
    }

    #[test]
    fn borrowing_checks_the_layout_and_writing_panics() {
        let memory = [0u16; 8];
        let data = memory.as_ptr() as *const u8;
        let borrow = |stride: usize, offset: usize, width: usize| {
            // SAFETY: at most 16 bytes from within the Vec's 16 are read,
            // and only when the layout is accepted (the cases below that
            // succeed stay inside it).
            unsafe {
                HostImage::borrowed(
                    PixelFormat::Gray16,
                    width,
                    2,
                    stride,
                    data.add(offset),
                    Box::new(()),
                )
            }
        };
        assert_eq!(borrow(3, 0, 1).unwrap_err(), BorrowError::Stride);
        assert_eq!(borrow(4, 0, 4).unwrap_err(), BorrowError::Stride);
        assert_eq!(borrow(4, 1, 1).unwrap_err(), BorrowError::Misaligned);
        assert_eq!(borrow(4, 0, 0).unwrap_err(), BorrowError::Empty);
        let mut img = borrow(8, 0, 4).unwrap();
        let write = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            img.row_bytes_mut(0)[0] = 1;
        }));
        assert!(write.is_err(), "a borrowed image is read-only");
        assert!(memory.iter().all(|&v| v == 0));
    }

    #[test]
    fn absurd_sizes_fail_cleanly() {
        assert!(HostImage::zeroed(PixelFormat::GrayF32, usize::MAX / 2, 3).is_none());
    }
}
