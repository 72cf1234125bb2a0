//! The readers' fuzzer, a long run: `cargo run --release --example
//! fuzz_readers -- [INPUTS_PER_SEED] [SEED]` (default 100 000 and 1).
//! Per seed (a frame of every format, and PLY and XYZ streams): inputs,
//! items read (frames and errors), errors, the slowest input, the largest
//! allocation, the time; then every fault found with its input (a panic, a
//! hang past 10 s, an allocation beyond the point limit, a frame lost).

#[path = "mutate.rs"]
mod mutate;

use skelstream::input::ReadLimits;
use std::time::Duration;

#[global_allocator]
static ALLOC: mutate::CountingAlloc = mutate::CountingAlloc::new();

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let seed: u64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let limits = ReadLimits {
        max_points: 10_000,
        min_points: 10,
    };
    let seeds = mutate::seeds();
    let mut faults = 0;
    println!(
        "{n} inputs a seed, max_points {}, allocation bound {} bytes",
        limits.max_points,
        mutate::allowed_alloc(&limits)
    );
    for (k, s) in seeds.iter().enumerate() {
        let t = mutate::fuzz(
            s,
            &seeds,
            n,
            seed * 1000 + k as u64,
            limits,
            Duration::from_secs(10),
            &ALLOC,
        );
        println!(
            "{:>14}: {} inputs, {} items ({} errors), slowest {:.1} ms, largest allocation {} bytes, {:.1} s",
            s.name,
            t.inputs,
            t.frames,
            t.errors,
            t.slowest.as_secs_f64() * 1e3,
            t.largest_alloc,
            t.time.as_secs_f64()
        );
        for (fault, input) in &t.faults {
            faults += 1;
            println!("  FAULT {fault}: {:?}", String::from_utf8_lossy(input));
        }
    }
    println!("{faults} faults");
}
