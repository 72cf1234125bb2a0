//! What the benchmark examples share.

use std::path::PathBuf;

/// The `skelstream` binary of the same build as the running example
/// (`target/<profile>/skelstream`, beside `target/<profile>/examples/`);
/// build it first with `cargo build --release`.
pub fn skelstream_binary() -> PathBuf {
    let exe = std::env::current_exe().expect("exe");
    exe.parent()
        .and_then(|d| d.parent())
        .map(|d| d.join("skelstream"))
        .expect("target dir")
}
