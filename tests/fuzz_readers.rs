//! A short run of the readers' fuzzer (`tools/fuzz/mutate.rs`): mutated
//! frames of every format and mutated streams neither panic, hang, allocate
//! beyond the point limit nor lose a frame. The long run is the
//! `fuzz_readers` tool.

#[path = "../tools/fuzz/mutate.rs"]
mod mutate;

use skelstream::input::ReadLimits;
use std::time::Duration;

#[global_allocator]
static ALLOC: mutate::CountingAlloc = mutate::CountingAlloc::new();

/// Inputs a seed.
const INPUTS: usize = 500;

#[test]
fn fuzzed_readers_do_not_panic_hang_overallocate_or_lose_frames() {
    let limits = ReadLimits {
        max_points: 10_000,
        min_points: 10,
    };
    let seeds = mutate::seeds();
    for (k, s) in seeds.iter().enumerate() {
        let t = mutate::fuzz(
            s,
            &seeds,
            INPUTS,
            1 + k as u64,
            limits,
            Duration::from_secs(5),
            &ALLOC,
        );
        assert_eq!(t.inputs, INPUTS, "{}", s.name);
        for (fault, input) in &t.faults {
            eprintln!("{}: {fault}\n{:?}", s.name, String::from_utf8_lossy(input));
        }
        assert!(t.faults.is_empty(), "{}: {} faults", s.name, t.faults.len());
        assert!(t.frames >= t.inputs / 2, "{}: {} items", s.name, t.frames);
    }
}
