//! Run statistics for `--stats`: per-stage time per frame, latency, peak
//! memory.

use crate::stream::threads::RunReport;

/// Peak resident set size of this process in bytes (`VmHWM` of
/// `/proc/self/status`), where the system reports it.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// A few lines for stderr: each stage's mean busy time per item, the mean
/// latency from arrival to first event, and the peak memory.
pub fn format_report(r: &RunReport) -> String {
    let mut s = format!(
        "{} frames ({} errors) in {:.2} s: {:.1} frames/s\n",
        r.frames,
        r.errors,
        r.seconds,
        r.frames as f64 / r.seconds.max(1e-9)
    );
    for t in &r.stages {
        s += &format!(
            "  {:<18} {:>8.2} ms/item over {} items\n",
            t.stage,
            t.mean_ms(),
            t.items
        );
    }
    s += &format!(
        "  latency (arrival to first event) {:.1} ms\n",
        r.latency_ms
    );
    if let Some(b) = peak_rss_bytes() {
        s += &format!("  peak memory {:.1} MiB\n", b as f64 / (1024.0 * 1024.0));
    }
    s
}
