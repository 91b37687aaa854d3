//! Big working buffers in transparent huge pages, where Linux offers them.
//!
//! An update at batch 1024 walks about 15 MB of activations, and a sampled mini-batch reads
//! 1024 rows scattered over the replay buffer (224 MB at 10^6 transitions of walker). In 4 KiB
//! pages that is more than the CPU's TLB covers (2048 entries, 8 MiB on Zen 3), and on a
//! virtual machine each TLB miss walks two page tables. In 2 MiB pages it fits.
//! With the activations in huge pages an update at batch 1024 took 6 % less time
//! (`bench_update --ours-only`, Zen 3 VM, THP "madvise";
//! `docs/history/2026-12-18-sac_eo-update-measurements.md`).
//! The replay buffer is advised for the same reason; its share was not measured apart (the
//! benchmark's buffer is small).

const HUGE_PAGE: usize = 2 << 20;

/// `len` zeros starting at `offset` of the returned vector, the offset placing them at a
/// huge-page boundary when they are long enough to fill whole huge pages (then the vector is
/// one huge page longer), the whole huge pages among them advised as [`advise_huge_pages`]
/// does.
pub fn huge_page_zeros(len: usize) -> (Vec<f32>, usize) {
    const FLOATS_PER_PAGE: usize = HUGE_PAGE / std::mem::size_of::<f32>();
    if len < 2 * FLOATS_PER_PAGE {
        let buffer = vec![0.0; len];
        advise_huge_pages(&buffer);
        return (buffer, 0);
    }
    let buffer = vec![0.0; len + FLOATS_PER_PAGE];
    let misalignment = buffer.as_ptr() as usize % HUGE_PAGE / std::mem::size_of::<f32>();
    let offset = (FLOATS_PER_PAGE - misalignment) % FLOATS_PER_PAGE;
    advise_huge_pages(&buffer[offset..offset + len]);
    (buffer, offset)
}

/// Asks the kernel to back the whole 2 MiB pages inside `buffer` with transparent huge pages
/// (`madvise(MADV_HUGEPAGE)`; honoured when
/// `/sys/kernel/mm/transparent_hugepage/enabled` is `madvise` or `always`, ignored otherwise
/// and on other systems). Call it before the buffer is first written: its pages are then
/// faulted in huge (a fresh `vec![0.0; n]` of this size is untouched `mmap` memory).
pub fn advise_huge_pages(buffer: &[f32]) {
    #[cfg(target_os = "linux")]
    {
        let start = buffer.as_ptr() as usize;
        let first = start.next_multiple_of(HUGE_PAGE);
        let end = (start + std::mem::size_of_val(buffer)) / HUGE_PAGE * HUGE_PAGE;
        if end > first {
            // SAFETY: the range lies inside `buffer`'s own allocation; MADV_HUGEPAGE changes
            // only how the kernel backs those pages, never their contents. A kernel without
            // THP answers EINVAL, which changes nothing, so the result is not checked.
            unsafe { libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE) };
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = buffer;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_page_zeros_start_long_buffers_at_a_huge_page() {
        let floats_per_page = HUGE_PAGE / 4;
        for len in [
            0,
            1,
            1000,
            floats_per_page,
            2 * floats_per_page,
            5 * floats_per_page + 7,
        ] {
            let (buffer, offset) = huge_page_zeros(len);
            assert!(buffer.len() >= offset + len, "len {len}");
            assert!(buffer[offset..offset + len].iter().all(|&v| v == 0.0));
            let start = buffer[offset..].as_ptr() as usize;
            if len >= 2 * floats_per_page {
                assert_eq!(start % HUGE_PAGE, 0, "len {len}");
                assert_eq!(buffer.len(), len + floats_per_page);
            } else {
                assert_eq!((offset, buffer.len()), (0, len));
            }
        }
    }
}
