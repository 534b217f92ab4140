//! The program's allocator: the system's, asking the kernel for transparent huge pages
//! (`madvise(MADV_HUGEPAGE)`) on every block of [`HUGE`] bytes or more.
//!
//! A held 200^3 run with the measure touches 0.76-0.8 GB of fresh memory in huge pages (the
//! meshes, the check's edge lists, the measure's voxels: 380-400 huge-page faults by
//! `/proc/vmstat`, 30 000-100 000 page faults in all); in 4 KiB pages each huge page would be
//! 512 faults and as many TLB entries. Linux's default (`enabled` set to `madvise`) gives huge
//! pages only where a program asks. Where huge pages are off or always on, the advice changes
//! nothing; where the call fails, the block is used as it is. Keeping freed large blocks for
//! reuse, instead of handing them back, was tried and left (README, the eleventh session).

use std::alloc::{GlobalAlloc, Layout, System};

/// Blocks from this size on are advised (the size of one huge page).
pub const HUGE: usize = 2 << 20;

/// The system allocator, with huge pages advised for large blocks.
pub struct HugePages;

/// Advises huge pages for the whole pages inside `len` bytes from `ptr`.
fn advise(ptr: *mut u8, len: usize) {
    const PAGE: usize = 4096;
    let start = (ptr as usize).next_multiple_of(PAGE);
    let end = (ptr as usize + len) & !(PAGE - 1);
    if end > start {
        // SAFETY: [start, end) lies inside a block the allocator just handed out, and
        // MADV_HUGEPAGE only changes how the kernel backs those pages, never their contents.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

/// `p`, a block of `size` bytes (or null), with huge pages advised when it is large.
fn advised(p: *mut u8, size: usize) -> *mut u8 {
    if !p.is_null() && size >= HUGE {
        advise(p, size);
    }
    p
}

// SAFETY: every call is forwarded to `System` with the same arguments; `advise` only adds
// advice on memory of the returned block.
unsafe impl GlobalAlloc for HugePages {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract for `alloc` is `System.alloc`'s.
        advised(unsafe { System.alloc(layout) }, layout.size())
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        advised(unsafe { System.alloc_zeroed(layout) }, layout.size())
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size < HUGE || new_size <= layout.size() {
            // SAFETY: as for `alloc`, with `ptr` and `layout` from this allocator.
            return unsafe { System.realloc(ptr, layout, new_size) };
        }
        // Growing into a large block: a new advised block and a copy, so that the copy lands
        // in huge pages (the system's realloc copies into a block it did not advise).
        // SAFETY: `new_size` is non-zero and, rounded to the alignment, does not overflow
        // (realloc's contract), so the layout is valid.
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        // SAFETY: as for `alloc`.
        let p = unsafe { self.alloc(new_layout) };
        if !p.is_null() {
            // SAFETY: both blocks are live and distinct, the old one `layout.size()` bytes
            // (less than `new_size`); the old block is freed with its own layout.
            unsafe {
                std::ptr::copy_nonoverlapping(ptr, p, layout.size());
                System.dealloc(ptr, layout);
            }
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` and `layout` come from this allocator, which got them from `System`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[cfg(test)]
mod test {
    use super::HUGE;

    /// The VmFlags of the mapping that holds `addr`, from /proc/self/smaps.
    fn vm_flags(addr: usize) -> Option<String> {
        let smaps = std::fs::read_to_string("/proc/self/smaps").ok()?;
        let mut inside = false;
        for line in smaps.lines() {
            let range = line.split_whitespace().next().unwrap_or("");
            if let Some((lo, hi)) = range.split_once('-') {
                if let (Ok(lo), Ok(hi)) =
                    (usize::from_str_radix(lo, 16), usize::from_str_radix(hi, 16))
                {
                    inside = (lo..hi).contains(&addr);
                    continue;
                }
            }
            if inside {
                if let Some(flags) = line.strip_prefix("VmFlags:") {
                    return Some(flags.trim().to_string());
                }
            }
        }
        None
    }

    #[test]
    fn large_blocks_keep_their_contents_and_are_advised() {
        // Grown from small to large and larger (realloc's copy), shrunk, and zeroed.
        let mut v: Vec<u32> = (0..1000).collect();
        for target in [HUGE, 3 * HUGE, 40 * HUGE] {
            let n = v.len();
            v.reserve_exact(target / 4 - n);
            v.extend((n as u32..).take(target / 4 - n));
            assert!(v.iter().enumerate().all(|(i, &x)| x == i as u32));
        }
        v.truncate(HUGE / 8);
        v.shrink_to_fit();
        assert!(v.iter().enumerate().all(|(i, &x)| x == i as u32));
        let zeros = vec![0u64; 5 * HUGE / 8];
        assert!(zeros.iter().all(|&x| x == 0));
        let big: Vec<u8> = vec![7; 8 * HUGE];
        if !std::path::Path::new("/sys/kernel/mm/transparent_hugepage").exists() {
            eprintln!("skipped the advice check: this kernel has no transparent huge pages");
            return;
        }
        for addr in [
            big.as_ptr() as usize + HUGE,
            zeros.as_ptr() as usize + HUGE / 2,
        ] {
            let flags = vm_flags(addr).expect("the block's mapping in /proc/self/smaps");
            assert!(flags.split(' ').any(|f| f == "hg"), "{flags}");
        }
    }
}
