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

use std::alloc::{GlobalAlloc, Layout, System};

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

// SAFETY: every method hands the request to `System` unchanged and only advises the block it
// returns.
unsafe impl GlobalAlloc for HugePageAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let ptr = unsafe { System.alloc(layout) };
        advise(ptr, layout.size());
        ptr
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let ptr = unsafe { System.alloc_zeroed(layout) };
        advise(ptr, layout.size());
        ptr
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let ptr = unsafe { System.realloc(ptr, layout, new_size) };
        advise(ptr, new_size);
        ptr
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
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
