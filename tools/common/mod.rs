//! What the developer tools share (each uses some of it).
#![allow(dead_code)]

use std::path::PathBuf;

/// The environment variable `name` parsed as a `T` (a parameter study's
/// override), or `default` when it is unset or does not parse.
pub fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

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

/// Writes `events` to the file `path` as NDJSON, the format `skelstream
/// run` writes (what the `EVENTS=FILE` overrides do); panics on an I/O
/// error, naming the file.
pub fn write_events(path: &str, events: &[skelstream::Event]) {
    use std::io::Write;
    let file = std::fs::File::create(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut out = std::io::BufWriter::new(file);
    for e in events {
        skelstream::output::event::write_event(&mut out, e)
            .unwrap_or_else(|e| panic!("{path}: {e}"));
    }
    out.flush().unwrap_or_else(|e| panic!("{path}: {e}"));
}

/// `base` with the settings of the environment variable `SET`
/// (`"path=value;path=value"`, as `skelstream run --set` takes them);
/// panics on a setting that does not apply, naming it.
pub fn config_from_env(mut base: skelstream::Config) -> skelstream::Config {
    let settings = settings_from_env();
    if !settings.is_empty() {
        base.set_all(settings.iter().map(String::as_str))
            .unwrap_or_else(|e| panic!("SET: {e}"));
    }
    base
}

/// The settings of the environment variable `SET` (`"path=value;path=value"`),
/// one `path=value` each; none when it is unset.
pub fn settings_from_env() -> Vec<String> {
    std::env::var("SET")
        .map(|set| {
            set.split(';')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect()
        })
        .unwrap_or_default()
}
