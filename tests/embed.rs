//! The library API against the binary: `Skeletonizer` and `skelstream run`
//! give the same events for the same frames and seed (their interleaving
//! of forward and final events aside).

mod common;

use skelstream::input::{FrameReader, ReadLimits};
use skelstream::{Config, Event, Mode, Skeletonizer};
use std::collections::BTreeMap;

/// Each event of `events` by (frame, stage or kind), as JSON; the summary's
/// wall-clock seconds left out.
fn by_frame(events: impl IntoIterator<Item = serde_json::Value>) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for mut e in events {
        let key = match e["type"].as_str() {
            Some("skeleton") => format!("{:05} {}", e["frame"], e["stage"]),
            Some("error") => format!("{:05} error", e["frame"]),
            _ => {
                e["seconds"] = serde_json::Value::Null;
                "summary".to_string()
            }
        };
        assert!(
            out.insert(key.clone(), e.to_string()).is_none(),
            "two events for {key}"
        );
    }
    out
}

/// The same frames through the binary and through the library, in `mode`
/// with a key frame every `every` frames: the same events.
fn same_events(dir: &std::path::Path, mode: Mode, every: usize) {
    let name = format!("{mode:?}").to_lowercase();
    let frames = dir.join("frames").display().to_string();
    let every_arg = every.to_string();
    let args = [
        "run",
        &frames,
        "--quiet",
        "--mode",
        &name,
        "--key-every",
        &every_arg,
        "--emit-initial",
    ];
    let out = common::run(&args, &[]);
    // One frame failed.
    assert_eq!(out.status.code(), Some(1), "{name}");
    let cli = by_frame(common::events(&out));
    let mut config = Config::for_mode(mode);
    config.keys.every = every;
    config.emit_initial = true;
    let mut skel = Skeletonizer::new(config);
    let mut events: Vec<Event> = Vec::new();
    for item in FrameReader::new(&[frames], ReadLimits::default()) {
        events.extend(skel.push_read(item));
    }
    events.extend(skel.finish());
    // Both through the text of an event line (serde_json's float parsing
    // is not exact, so a value is compared after the same round trip).
    let lib = by_frame(
        events
            .iter()
            .map(|e| serde_json::from_str(&serde_json::to_string(e).unwrap()).unwrap()),
    );
    assert_eq!(lib.len(), cli.len(), "{name}: event counts");
    let differ: Vec<&String> = cli.keys().filter(|k| lib.get(*k) != cli.get(*k)).collect();
    if let Ok(d) = std::env::var("EMBED_DUMP") {
        std::fs::write(
            format!("{d}/cli_{name}.json"),
            serde_json::to_string(&cli).unwrap(),
        )
        .unwrap();
        std::fs::write(
            format!("{d}/lib_{name}.json"),
            serde_json::to_string(&lib).unwrap(),
        )
        .unwrap();
    }
    assert!(differ.is_empty(), "{name}: events differ for {differ:?}");
}

#[test]
fn the_library_and_the_binary_give_the_same_events() {
    let dir = tempfile::tempdir().unwrap();
    common::succeed([
        "synth",
        "walker",
        &dir.path().display().to_string(),
        "--frames",
        "16",
        "--points",
        "5000",
    ]);
    // An unreadable frame in the middle of a segment.
    common::write(
        &dir.path().join("frames"),
        "frame_0007.ply",
        b"ply\nnot a header\n",
    );
    same_events(dir.path(), Mode::Propagate, 6);
    same_events(dir.path(), Mode::Initial, 6);
}
