//! The allocator of the binary and the network benchmarks: the system's, with transparent huge
//! pages asked for on large blocks.
//!
//! The network's activations and gradients are blocks of megabytes that glibc maps fresh from the
//! kernel for each allocation and unmaps on free, so every training step faults them in again,
//! 4 KiB at a time, and a measurable share of the paper-config step goes to zeroing and faulting
//! pages. `madvise(MADV_HUGEPAGE)` on such a block before it is touched lets the kernel fault it
//! in 2 MiB at a time: far fewer faults and a faster step. glibc does the same under
//! `GLIBC_TUNABLES=glibc.malloc.hugetlb=1`, which a program cannot set for its own process.
//! Replacing the allocator (mimalloc, jemalloc) was measured instead and dropped: both were
//! slower. The figures are in docs/benchmarks.md ("The allocator").
//!
//! Huge pages still have to be zeroed by the kernel each time a block is mapped afresh, which was
//! 13 % of the paper's training step at batch 32. A training step allocates the same blocks
//! as the step before, so freed large blocks are kept ([`BlockCache`], up to a quarter of the
//! machine's memory) and handed out again to a request of the same rounded size: no fault, no
//! kernel zeroing, and a zeroed request pays only a `memset` of the values it asked for.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// [`System`], advising transparent huge pages on blocks of [`ADVISE_FROM`] bytes or more.
pub struct HugePageAllocator;

/// Blocks from this size on are advised: a huge page needs a whole 2 MiB-aligned stretch of the
/// block, which a block of 4 MiB always holds.
pub const ADVISE_FROM: usize = 4 << 20;

const PAGE: usize = 4096;

/// The whole pages inside `[address, address + size)` as (start, length), if the block is large
/// enough to be advised.
pub fn advised_range(address: usize, size: usize) -> Option<(usize, usize)> {
    if size < ADVISE_FROM {
        return None;
    }
    let start = address.checked_add(PAGE - 1)? & !(PAGE - 1);
    let end = address.checked_add(size)? & !(PAGE - 1);
    (end > start).then(|| (start, end - start))
}

fn advise(ptr: *mut u8, size: usize) {
    #[cfg(target_os = "linux")]
    if !ptr.is_null()
        && let Some((start, length)) = advised_range(ptr as usize, size)
    {
        // SAFETY: the range lies within a block this allocator just returned; the advice only
        // changes how the kernel backs it. An error (THP off: EINVAL) leaves it as it was.
        unsafe {
            libc::madvise(start as *mut libc::c_void, length, libc::MADV_HUGEPAGE);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (ptr, size);
}

/// Large blocks are asked of `System` in multiples of this (a huge page), so that a freed block
/// fits every later request of its rounded size.
const BLOCK_GRAIN: usize = 2 << 20;

/// Freed blocks kept at most.
const CACHED_BLOCKS: usize = 512;

/// The layout `System` gives a large request: its size rounded up to [`BLOCK_GRAIN`]; `None` for
/// a small one (or one too large to round), which goes to `System` as it is.
fn large(layout: Layout) -> Option<Layout> {
    if layout.size() < ADVISE_FROM {
        return None;
    }
    let size = layout.size().checked_next_multiple_of(BLOCK_GRAIN)?;
    Layout::from_size_align(size, layout.align()).ok()
}

/// A freed large block: its address and `System`'s layout of it.
#[derive(Clone, Copy)]
struct Block {
    address: usize,
    layout: Layout,
}

/// Freed large blocks, oldest first, and their bytes in all.
struct BlockCache {
    blocks: [Option<Block>; CACHED_BLOCKS],
    len: usize,
    bytes: usize,
}

static CACHE: Mutex<BlockCache> = Mutex::new(BlockCache {
    blocks: [None; CACHED_BLOCKS],
    len: 0,
    bytes: 0,
});

/// The bytes the cache may keep: a quarter of the machine's memory, read once.
fn cache_limit() -> usize {
    static LIMIT: AtomicUsize = AtomicUsize::new(0);
    let limit = LIMIT.load(Ordering::Relaxed);
    if limit != 0 {
        return limit;
    }
    #[cfg(unix)]
    // SAFETY: sysconf only reads the system's configuration.
    let memory = unsafe {
        let pages = libc::sysconf(libc::_SC_PHYS_PAGES).max(0) as usize;
        pages.saturating_mul(libc::sysconf(libc::_SC_PAGESIZE).max(0) as usize)
    };
    #[cfg(not(unix))]
    let memory = 0;
    let limit = (memory / 4).max(1);
    LIMIT.store(limit, Ordering::Relaxed);
    limit
}

impl BlockCache {
    /// A kept block of exactly `layout` (size and alignment), taken out of the cache.
    fn take(&mut self, layout: Layout) -> Option<*mut u8> {
        let index = (0..self.len).find(|&i| self.blocks[i].is_some_and(|b| b.layout == layout))?;
        Some(self.remove(index).address as *mut u8)
    }

    /// Keeps `block`, first handing the oldest blocks to `free` while it would not fit; a block
    /// larger than `limit` goes to `free` itself.
    fn keep(&mut self, block: Block, limit: usize, mut free: impl FnMut(Block)) {
        let size = block.layout.size();
        if size > limit {
            return free(block);
        }
        // Ends: with no block kept, `bytes` is 0 and `size` fits.
        while self.len == CACHED_BLOCKS || self.bytes + size > limit {
            free(self.remove(0));
        }
        self.blocks[self.len] = Some(block);
        self.len += 1;
        self.bytes += size;
    }

    /// Takes out the block at `index`, keeping the others in order.
    fn remove(&mut self, index: usize) -> Block {
        let block = self.blocks[index].take().expect("a kept block");
        self.blocks.copy_within(index + 1..self.len, index);
        self.len -= 1;
        self.blocks[self.len] = None;
        self.bytes -= block.layout.size();
        block
    }
}

/// A kept block for `layout`, if the cache has one.
fn cached(layout: Layout) -> Option<*mut u8> {
    CACHE
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .take(layout)
}

// SAFETY: small requests go to `System` unchanged. A large one gets a block of `System`'s of at
// least its size and exactly its alignment, fresh or freed before with the same rounded layout
// (never handed out twice: a block is in the cache only between its free and its next
// allocation); zeroed requests are zeroed over their whole size.
unsafe impl GlobalAlloc for HugePageAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let Some(block) = large(layout) else {
            return unsafe { System.alloc(layout) };
        };
        if let Some(ptr) = cached(block) {
            return ptr;
        }
        let ptr = unsafe { System.alloc(block) };
        advise(ptr, block.size());
        ptr
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let Some(block) = large(layout) else {
            return unsafe { System.alloc_zeroed(layout) };
        };
        if let Some(ptr) = cached(block) {
            // SAFETY: the block holds at least `layout.size()` bytes.
            unsafe { ptr.write_bytes(0, layout.size()) };
            return ptr;
        }
        let ptr = unsafe { System.alloc_zeroed(block) };
        advise(ptr, block.size());
        ptr
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let new_layout = Layout::from_size_align(new_size, layout.align()).expect("a valid size");
        if large(layout).is_none() && large(new_layout).is_none() {
            return unsafe { System.realloc(ptr, layout, new_size) };
        }
        let grown = unsafe { self.alloc(new_layout) };
        if !grown.is_null() {
            // SAFETY: both blocks hold the smaller size; they are distinct blocks.
            unsafe {
                std::ptr::copy_nonoverlapping(ptr, grown, layout.size().min(new_size));
                self.dealloc(ptr, layout);
            }
        }
        grown
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        let Some(layout) = large(layout) else {
            return unsafe { System.dealloc(ptr, layout) };
        };
        let block = Block {
            address: ptr as usize,
            layout,
        };
        let limit = cache_limit();
        let mut cache = CACHE
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        // SAFETY: a block the cache lets go of is a live block of `System`'s with its layout,
        // no longer kept.
        cache.keep(block, limit, |block| unsafe {
            System.dealloc(block.address as *mut u8, block.layout)
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_whole_pages_of_large_blocks_are_advised() {
        assert_eq!(advised_range(0x1000_0010, ADVISE_FROM - 1), None);
        // A block 16 bytes past a page boundary (glibc's header): its first partial page is
        // left out, and so is its last.
        assert_eq!(
            advised_range(0x1000_0010, ADVISE_FROM),
            Some((0x1000_1000, ADVISE_FROM - PAGE))
        );
        assert_eq!(
            advised_range(0x1000_0000, ADVISE_FROM),
            Some((0x1000_0000, ADVISE_FROM))
        );
        assert_eq!(advised_range(usize::MAX - 10, ADVISE_FROM), None);
    }

    /// A freed block goes to the next request of its rounded size and alignment, zeroed if
    /// asked; one of another alignment gets a block of its own.
    #[test]
    fn a_freed_large_block_is_handed_out_again() {
        let allocator = HugePageAllocator;
        // Sizes no other test asks for, so that a parallel test cannot take the block.
        let layout = Layout::from_size_align(5 * ADVISE_FROM + 5000, 64).unwrap();
        let similar = Layout::from_size_align(5 * ADVISE_FROM + 9000, 64).unwrap();
        let aligned = Layout::from_size_align(5 * ADVISE_FROM + 5000, 4096).unwrap();
        unsafe {
            let first = allocator.alloc(layout);
            first.write_bytes(7, layout.size());
            allocator.dealloc(first, layout);
            let again = allocator.alloc_zeroed(similar);
            assert_eq!(again, first);
            let block = std::slice::from_raw_parts(again, similar.size());
            assert!(block.iter().all(|&b| b == 0));
            let other = allocator.alloc(aligned);
            assert_ne!(other, first);
            assert_eq!(other as usize % 4096, 0);
            allocator.dealloc(other, aligned);
            allocator.dealloc(again, similar);
        }
    }

    /// The cache lets its oldest blocks go to keep within its limit and its slots, and never
    /// keeps a block larger than the limit.
    #[test]
    fn the_cache_evicts_its_oldest_blocks() {
        let mut cache = BlockCache {
            blocks: [None; CACHED_BLOCKS],
            len: 0,
            bytes: 0,
        };
        let block = |address: usize, mib: usize| Block {
            address,
            layout: Layout::from_size_align(mib << 20, 64).unwrap(),
        };
        let mut freed = Vec::new();
        for (address, mib) in [(1, 4), (2, 4), (3, 2), (4, 6), (5, 12)] {
            cache.keep(block(address, mib), 10 << 20, |b| freed.push(b.address));
        }
        // 4 + 4 + 2 fill the 10 MiB; the 6 MiB block pushes out 1 and 2; 12 MiB never fits.
        assert_eq!(freed, [1, 2, 5]);
        assert_eq!((cache.len, cache.bytes), (2, 8 << 20));
        assert_eq!(cache.take(block(0, 6).layout), Some(4 as *mut u8));
        assert_eq!(cache.take(block(0, 6).layout), None);
        let mut freed = 0;
        for address in 0..CACHED_BLOCKS + 3 {
            cache.keep(block(address, 4), usize::MAX, |_| freed += 1);
        }
        assert_eq!((cache.len, freed), (CACHED_BLOCKS, 4));
    }

    #[test]
    fn advised_blocks_hold_what_is_written_through_growth_and_zeroing() {
        let allocator = HugePageAllocator;
        let layout = Layout::from_size_align(ADVISE_FROM + 123, 64).unwrap();
        unsafe {
            let zeroed = allocator.alloc_zeroed(layout);
            assert!(!zeroed.is_null());
            let block = std::slice::from_raw_parts(zeroed, layout.size());
            assert!(block.iter().all(|&b| b == 0));
            allocator.dealloc(zeroed, layout);

            let ptr = allocator.alloc(layout);
            for i in 0..layout.size() {
                *ptr.add(i) = (i % 251) as u8;
            }
            let grown = allocator.realloc(ptr, layout, 3 * ADVISE_FROM);
            let kept = std::slice::from_raw_parts(grown, layout.size());
            assert!(kept.iter().enumerate().all(|(i, &b)| b == (i % 251) as u8));
            allocator.dealloc(grown, Layout::from_size_align(3 * ADVISE_FROM, 64).unwrap());
        }
    }
}
