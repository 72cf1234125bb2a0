//! The `skelstream` command line. See `skelstream --help` and README.md.

mod cli;
mod live;

fn main() {
    bounded_heap();
    std::process::exit(cli::main());
}

/// Keeps glibc's malloc from fragmenting over a long stream. Large blocks
/// (a frame's points, trees and neighbour lists: 128 KiB and up) get their
/// own mappings, returned to the system when freed: by default glibc raises
/// that threshold each time such a block is freed, after which frame-sized
/// blocks come from the heaps and fragment them, and peak memory grew
/// with the stream's length. And the small blocks of the stage threads
/// share two heaps instead of one a thread: the frames' small allocations,
/// made on one thread and freed on another, left every heap partly used
/// (the measurements: docs/results.md, "Memory").
fn bounded_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called once,
    // before any other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
        libc::mallopt(libc::M_ARENA_MAX, 2);
    }
}
