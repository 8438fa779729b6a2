//! Reuse of freed image buffers.
//!
//! Large, freshly allocated buffers are expensive in a way that has nothing
//! to do with the pixels: the allocator maps new pages for each one and the
//! kernel zero-fills them one page fault at a time, and when the image is
//! freed the pages go back to the system, so the next image of the same size
//! pays again. An image pipeline allocates the same few sizes over and over
//! (every intermediate of a frame, and the same intermediates for the next
//! frame), so the host keeps freed buffers in a pool keyed by size class and
//! hands them out again. The ABI promises plugins zeroed output buffers,
//! so a reused buffer is cleared first; clearing memory that is already
//! mapped and warm in the cache costs far less than faulting in new pages.
//!
//! The pool is bounded: it never holds more than its byte limit of idle
//! buffers. A buffer freed when the pool is full first pushes out idle
//! buffers of other size classes (the workload has moved on to other sizes),
//! and is released to the system when it still does not fit. Idle buffers
//! only ever come from images that were alive, so in a steady workload the
//! pool holds no more than the run's peak image memory.
//!
//! Small buffers (below [`MIN_POOLED`]) are left to the system allocator,
//! which already recycles them cheaply.
//!
//! The process has one pool ([`BufferPool::global`]); its limit is
//! [`DEFAULT_LIMIT`], or `MMPIPE_POOL_BYTES` from the environment (`0`
//! turns reuse off). Counters ([`PoolStats`]) say how many buffers were
//! allocated and how many were reused, for tests and for `-v`.

use std::alloc::Layout;
use std::collections::BTreeMap;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

/// Alignment of every buffer, in bytes.
pub const ALIGN: usize = 64;

/// Buffers smaller than this are never pooled.
pub const MIN_POOLED: usize = 16 * 1024;

/// Default limit on the idle bytes the global pool keeps: 1 GiB.
pub const DEFAULT_LIMIT: usize = 1 << 30;

/// The size class of a pooled length: rounded up to an eighth of its power
/// of two, so a class wastes at most 12.5% and nearby sizes share buffers.
pub fn size_class(len: usize) -> usize {
    if len <= MIN_POOLED {
        return MIN_POOLED;
    }
    let octave = usize::BITS - 1 - len.leading_zeros();
    let step = 1usize << (octave - 3);
    len.div_ceil(step).saturating_mul(step)
}

/// Buffers at least this large are mapped from the system on their own
/// and, on Linux, backed by transparent huge pages.
pub const HUGE_PAGE: usize = 2 << 20;

/// One aligned, zero-initialised allocation of `size` bytes, freed on drop.
///
/// Blocks of [`HUGE_PAGE`] and more are anonymous memory maps on Unix:
/// fresh pages read as zero without being written (the kernel zeroes a
/// page when it is first touched, so a new image costs no separate
/// clearing pass), and on Linux the map is advised to use 2 MiB pages.
/// Image kernels stream through buffers of tens of MiB, and with 4 KiB
/// pages every 4 KiB crossed needs its own TLB entry: measured on a 4096²
/// u8 erosion, 1 thread, huge pages made a 3×3 window about 30% faster and
/// a 15×15 window about 18% (numpy, whose arrays the Python peers use,
/// advises huge pages for large arrays too).
pub(crate) struct Block {
    ptr: NonNull<u8>,
    size: usize,
}

// SAFETY: a `Block` owns its allocation exclusively, like a `Box<[u8]>`.
unsafe impl Send for Block {}
// SAFETY: shared references only allow reads.
unsafe impl Sync for Block {}

impl Block {
    fn layout(size: usize) -> Option<Layout> {
        Layout::from_size_align(size.max(1), ALIGN).ok()
    }

    /// A zeroed allocation of `size` bytes; `None` when the system refuses.
    fn zeroed(size: usize) -> Option<Block> {
        #[cfg(unix)]
        if size >= HUGE_PAGE {
            return Self::mapped(size);
        }
        let layout = Self::layout(size)?;
        // SAFETY: the layout has a non-zero size.
        let ptr = unsafe { std::alloc::alloc_zeroed(layout) };
        NonNull::new(ptr).map(|ptr| Block { ptr, size })
    }

    /// Whether the block is a map of its own ([`Block::mapped`]).
    #[cfg(unix)]
    fn is_mapped(&self) -> bool {
        self.size >= HUGE_PAGE
    }

    /// Bytes mapped for a block of `size` bytes: whole huge pages.
    #[cfg(unix)]
    fn mapped_len(size: usize) -> Option<usize> {
        size.checked_next_multiple_of(HUGE_PAGE)
    }

    /// A map of its own for `size` bytes, rounded up to whole huge pages.
    #[cfg(unix)]
    fn mapped(size: usize) -> Option<Block> {
        let len = Self::mapped_len(size)?;
        // SAFETY: an anonymous private map at an address the kernel picks;
        // no existing memory is affected.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return None;
        }
        #[cfg(target_os = "linux")]
        // SAFETY: the range is the map just made; the advice changes only
        // how it is backed, never its contents, and a refusal is harmless.
        unsafe {
            libc::madvise(ptr, len, libc::MADV_HUGEPAGE);
        }
        NonNull::new(ptr.cast()).map(|ptr| Block { ptr, size })
    }

    pub(crate) fn as_ptr(&self) -> *mut u8 {
        self.ptr.as_ptr()
    }

    /// The first `len` bytes (`len <= size`).
    pub(crate) fn bytes(&self, len: usize) -> &[u8] {
        assert!(len <= self.size);
        // SAFETY: the allocation holds `size >= len` bytes, all initialised
        // (zeroed at allocation, written only through these slices since).
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), len) }
    }

    /// The first `len` bytes, writable.
    pub(crate) fn bytes_mut(&mut self, len: usize) -> &mut [u8] {
        assert!(len <= self.size);
        // SAFETY: as above, and `&mut self` is unique.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), len) }
    }
}

impl Drop for Block {
    fn drop(&mut self) {
        #[cfg(unix)]
        if self.is_mapped() {
            let len = Self::mapped_len(self.size).expect("the map was made with this length");
            // SAFETY: `ptr` is the start of a map of `len` bytes made in
            // `Block::mapped` and not unmapped since.
            unsafe { libc::munmap(self.ptr.as_ptr().cast(), len) };
            return;
        }
        let layout = Self::layout(self.size).expect("layout was valid at allocation");
        // SAFETY: allocated in `zeroed` with this very layout.
        unsafe { std::alloc::dealloc(self.ptr.as_ptr(), layout) }
    }
}

/// What the pool has done so far (counters only grow).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PoolStats {
    /// Buffers allocated from the system (pooled sizes and small ones).
    pub allocated: u64,
    /// Buffers served from the pool instead (cleared first).
    pub reused: u64,
    /// Bytes allocated from the system.
    pub allocated_bytes: u64,
    /// Bytes served from the pool.
    pub reused_bytes: u64,
    /// Freed buffers kept for reuse.
    pub kept: u64,
    /// Buffers released to the system because the pool was full (including
    /// idle ones pushed out to make room).
    pub released: u64,
    /// Idle buffers in the pool now.
    pub idle_buffers: usize,
    /// Idle bytes in the pool now.
    pub idle_bytes: usize,
    /// Largest number of idle bytes held at once.
    pub peak_idle_bytes: usize,
    /// The limit on idle bytes.
    pub limit: usize,
}

impl PoolStats {
    /// The counters' growth since `earlier` (the gauges are this snapshot's).
    pub fn since(&self, earlier: &PoolStats) -> PoolStats {
        PoolStats {
            allocated: self.allocated - earlier.allocated,
            reused: self.reused - earlier.reused,
            allocated_bytes: self.allocated_bytes - earlier.allocated_bytes,
            reused_bytes: self.reused_bytes - earlier.reused_bytes,
            kept: self.kept - earlier.kept,
            released: self.released - earlier.released,
            ..*self
        }
    }

    /// Reused buffers as a share of all buffers handed out, in percent.
    pub fn reuse_percent(&self) -> f64 {
        let total = self.allocated + self.reused;
        if total == 0 {
            0.0
        } else {
            100.0 * self.reused as f64 / total as f64
        }
    }
}

#[derive(Default)]
struct Idle {
    /// Idle blocks by size class (every block's size is its class).
    classes: BTreeMap<usize, Vec<Block>>,
    bytes: usize,
    buffers: usize,
    peak: usize,
}

/// A bounded pool of idle buffers, by size class.
pub struct BufferPool {
    idle: Mutex<Idle>,
    limit: AtomicUsize,
    allocated: AtomicU64,
    reused: AtomicU64,
    allocated_bytes: AtomicU64,
    reused_bytes: AtomicU64,
    kept: AtomicU64,
    released: AtomicU64,
}

impl std::fmt::Debug for BufferPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BufferPool")
            .field("stats", &self.stats())
            .finish()
    }
}

impl BufferPool {
    /// An empty pool keeping at most `limit` idle bytes.
    pub fn new(limit: usize) -> BufferPool {
        BufferPool {
            idle: Mutex::new(Idle::default()),
            limit: AtomicUsize::new(limit),
            allocated: AtomicU64::new(0),
            reused: AtomicU64::new(0),
            allocated_bytes: AtomicU64::new(0),
            reused_bytes: AtomicU64::new(0),
            kept: AtomicU64::new(0),
            released: AtomicU64::new(0),
        }
    }

    /// The process's pool, which every [`crate::HostImage`] draws from.
    pub fn global() -> &'static BufferPool {
        static GLOBAL: OnceLock<BufferPool> = OnceLock::new();
        GLOBAL.get_or_init(|| {
            let limit = std::env::var("MMPIPE_POOL_BYTES")
                .ok()
                .and_then(|v| v.trim().parse().ok())
                .unwrap_or(DEFAULT_LIMIT);
            BufferPool::new(limit)
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Idle> {
        self.idle.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The limit on idle bytes.
    pub fn limit(&self) -> usize {
        self.limit.load(Ordering::Relaxed)
    }

    /// Changes the limit, releasing idle buffers beyond it.
    pub fn set_limit(&self, bytes: usize) {
        self.limit.store(bytes, Ordering::Relaxed);
        let evicted = {
            let mut idle = self.lock();
            evict(&mut idle, bytes, None)
        };
        self.released.fetch_add(evicted.len() as u64, Ordering::Relaxed);
    }

    /// Releases every idle buffer to the system.
    pub fn clear(&self) {
        let evicted = {
            let mut idle = self.lock();
            evict(&mut idle, 0, None)
        };
        self.released.fetch_add(evicted.len() as u64, Ordering::Relaxed);
    }

    /// A snapshot of the counters.
    pub fn stats(&self) -> PoolStats {
        let idle = self.lock();
        PoolStats {
            allocated: self.allocated.load(Ordering::Relaxed),
            reused: self.reused.load(Ordering::Relaxed),
            allocated_bytes: self.allocated_bytes.load(Ordering::Relaxed),
            reused_bytes: self.reused_bytes.load(Ordering::Relaxed),
            kept: self.kept.load(Ordering::Relaxed),
            released: self.released.load(Ordering::Relaxed),
            idle_buffers: idle.buffers,
            idle_bytes: idle.bytes,
            peak_idle_bytes: idle.peak,
            limit: self.limit(),
        }
    }

    /// A zeroed block of at least `len` bytes, from the pool when one of
    /// its size class is idle. The second value says whether the block
    /// belongs back in the pool when freed.
    #[cfg(test)]
    pub(crate) fn take(&self, len: usize) -> Option<(Block, bool)> {
        self.take_with(len, true)
    }

    /// As [`BufferPool::take`]; with `clear` false a reused block keeps the
    /// bytes of the image it held (for outputs the operator overwrites
    /// whole). Fresh blocks are always zeroed.
    pub(crate) fn take_with(&self, len: usize, clear: bool) -> Option<(Block, bool)> {
        if len < MIN_POOLED {
            let block = Block::zeroed(len)?;
            self.count_fresh(len);
            return Some((block, false));
        }
        let class = size_class(len);
        let reused = {
            let mut idle = self.lock();
            let block = idle.classes.get_mut(&class).and_then(Vec::pop);
            if let Some(b) = &block {
                idle.bytes -= b.size;
                idle.buffers -= 1;
            }
            block
        };
        match reused {
            Some(mut block) => {
                // The ABI promises zeroed output buffers; only the bytes the
                // image uses are ever exposed, so only those are cleared.
                if clear {
                    block.bytes_mut(len).fill(0);
                }
                self.reused.fetch_add(1, Ordering::Relaxed);
                self.reused_bytes.fetch_add(len as u64, Ordering::Relaxed);
                Some((block, true))
            }
            None => {
                let block = Block::zeroed(class)?;
                self.count_fresh(class);
                Some((block, true))
            }
        }
    }

    fn count_fresh(&self, bytes: usize) {
        self.allocated.fetch_add(1, Ordering::Relaxed);
        self.allocated_bytes.fetch_add(bytes as u64, Ordering::Relaxed);
    }

    /// Takes a freed block back, or releases it when the pool is full.
    pub(crate) fn give(&self, block: Block) {
        let limit = self.limit();
        let size = block.size;
        // Released blocks are freed after the lock is dropped.
        let mut released = Vec::new();
        {
            let mut idle = self.lock();
            if size > limit {
                released.push(block);
            } else {
                if idle.bytes + size > limit {
                    released = evict(&mut idle, limit - size, Some(size));
                }
                if idle.bytes + size > limit {
                    released.push(block);
                } else {
                    idle.classes.entry(size).or_default().push(block);
                    idle.bytes += size;
                    idle.buffers += 1;
                    idle.peak = idle.peak.max(idle.bytes);
                    self.kept.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        self.released.fetch_add(released.len() as u64, Ordering::Relaxed);
    }
}

/// Removes idle blocks until at most `target` bytes are idle, from the
/// largest classes first and never from class `spare`; returns them for the
/// caller to free outside the lock.
fn evict(idle: &mut Idle, target: usize, spare: Option<usize>) -> Vec<Block> {
    let mut out = Vec::new();
    let others: Vec<usize> = idle
        .classes
        .keys()
        .rev()
        .copied()
        .filter(|&c| Some(c) != spare)
        .collect();
    for class in others {
        let Some(list) = idle.classes.get_mut(&class) else {
            continue;
        };
        while idle.bytes > target {
            let Some(b) = list.pop() else { break };
            idle.bytes -= b.size;
            idle.buffers -= 1;
            out.push(b);
        }
        if list.is_empty() {
            idle.classes.remove(&class);
        }
        if idle.bytes <= target {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool(limit: usize) -> BufferPool {
        BufferPool::new(limit)
    }

    #[test]
    fn size_classes_round_up_by_an_eighth_at_most() {
        assert_eq!(size_class(1), MIN_POOLED);
        assert_eq!(size_class(MIN_POOLED), MIN_POOLED);
        for len in [
            MIN_POOLED + 1,
            100_000,
            1 << 20,
            (1 << 20) + 1,
            4096 * 4096 * 4,
            3 * 4097 * 64,
        ] {
            let c = size_class(len);
            assert!(c >= len, "{len} -> {c}");
            assert!((c - len) * 8 <= len, "{len} -> {c}");
            assert_eq!(size_class(c), c, "a class is its own class");
        }
        assert_eq!(size_class(1 << 20), 1 << 20);
    }

    #[test]
    fn a_buffer_taken_for_overwrite_keeps_its_old_bytes_and_a_fresh_one_is_zero() {
        let p = pool(1 << 24);
        let (fresh, _) = p.take_with(100_000, false).unwrap();
        assert!(fresh.bytes(100_000).iter().all(|&b| b == 0));
        let mut fresh = fresh;
        fresh.bytes_mut(100_000).fill(7);
        p.give(fresh);
        let (again, _) = p.take_with(100_000, false).unwrap();
        assert!(again.bytes(100_000).iter().all(|&b| b == 7), "not cleared");
        p.give(again);
        let (cleared, _) = p.take(100_000).unwrap();
        assert!(cleared.bytes(100_000).iter().all(|&b| b == 0));
    }

    #[test]
    fn a_freed_buffer_is_reused_and_comes_back_zeroed() {
        let p = pool(1 << 24);
        let (mut a, pooled) = p.take(100_000).unwrap();
        assert!(pooled);
        let ptr = a.as_ptr();
        a.bytes_mut(100_000).fill(0xAB);
        p.give(a);
        assert_eq!(p.stats().idle_buffers, 1);
        // A nearby size of the same class gets the same memory, cleared.
        let (b, _) = p.take(size_class(100_000) - 7).unwrap();
        assert_eq!(b.as_ptr(), ptr);
        assert!(b.bytes(size_class(100_000) - 7).iter().all(|&x| x == 0));
        let s = p.stats();
        assert_eq!((s.allocated, s.reused, s.kept, s.idle_buffers), (1, 1, 1, 0));
        assert_eq!(b.as_ptr() as usize % ALIGN, 0);
    }

    #[test]
    fn huge_buffers_are_own_maps_zeroed_aligned_and_reused() {
        // Big enough for its own map: zero on arrival, writable to the end,
        // cleared on reuse, unmapped on drop.
        let p = pool(1 << 26);
        let len = 3 * HUGE_PAGE + 12_345;
        let (mut a, _) = p.take(len).unwrap();
        assert!(a.bytes(len).iter().all(|&x| x == 0));
        assert_eq!(a.as_ptr() as usize % ALIGN, 0);
        let ptr = a.as_ptr();
        a.bytes_mut(len).fill(0x5A);
        p.give(a);
        let (b, _) = p.take(len).unwrap();
        assert_eq!(b.as_ptr(), ptr);
        assert!(b.bytes(len).iter().all(|&x| x == 0));
        drop(b);
        let (fresh, _) = p.take_with(2 * HUGE_PAGE, false).unwrap();
        assert!(fresh.bytes(2 * HUGE_PAGE).iter().all(|&x| x == 0));
    }

    #[test]
    fn other_classes_and_small_buffers_are_not_shared() {
        let p = pool(1 << 24);
        let (a, _) = p.take(1 << 20).unwrap();
        p.give(a);
        let (b, _) = p.take(1 << 21).unwrap();
        let (small, pooled) = p.take(100).unwrap();
        assert!(!pooled);
        let s = p.stats();
        assert_eq!((s.allocated, s.reused, s.idle_buffers), (3, 0, 1));
        drop((b, small));
    }

    #[test]
    fn the_limit_bounds_idle_bytes() {
        let mb = 1 << 20;
        let p = pool(3 * mb);
        let blocks: Vec<Block> = (0..5).map(|_| p.take(mb).unwrap().0).collect();
        for b in blocks {
            p.give(b);
        }
        let s = p.stats();
        assert_eq!((s.kept, s.released, s.idle_bytes), (3, 2, 3 * mb));
        assert!(s.peak_idle_bytes <= 3 * mb);
        // A bigger class pushes out idle buffers of other classes.
        let (big, _) = p.take(2 * mb).unwrap();
        p.give(big);
        let s = p.stats();
        assert_eq!(s.idle_bytes, 3 * mb, "{s:?}");
        assert_eq!(s.idle_buffers, 2);
        // Lowering the limit releases at once; a block above it is never kept.
        p.set_limit(mb);
        assert!(p.stats().idle_bytes <= mb);
        let (huge, _) = p.take(4 * mb).unwrap();
        p.give(huge);
        assert!(p.stats().idle_bytes <= mb);
        p.clear();
        assert_eq!(p.stats().idle_bytes, 0);
    }

    #[test]
    fn a_zero_limit_turns_reuse_off() {
        let p = pool(0);
        let (a, _) = p.take(1 << 20).unwrap();
        p.give(a);
        let (_b, _) = p.take(1 << 20).unwrap();
        let s = p.stats();
        assert_eq!((s.allocated, s.reused, s.released), (2, 0, 1));
    }

    #[test]
    fn stats_since_gives_the_growth() {
        let p = pool(1 << 24);
        let before = p.stats();
        let (a, _) = p.take(1 << 20).unwrap();
        p.give(a);
        let (_b, _) = p.take(1 << 20).unwrap();
        let d = p.stats().since(&before);
        assert_eq!((d.allocated, d.reused), (1, 1));
        assert_eq!(d.reuse_percent(), 50.0);
    }
}
