//! The `skelstream` command line. See `skelstream --help` and README.md.

fn main() {
    bounded_heap();
    std::process::exit(skelstream::cli::main());
}

/// Makes glibc's malloc give large blocks (a frame's points, trees and
/// neighbour lists: 128 KiB and up) their own mappings, returned to the
/// system when freed. By default glibc raises that threshold each time such
/// a block is freed, after which frame-sized blocks come from the per-thread
/// heaps and fragment them: peak memory then creeps up with the length of
/// the stream (47 → 56 MiB from 300 to 3000 frames; with this, 38 → 40).
fn bounded_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator parameter; it is called once,
    // before any other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}
