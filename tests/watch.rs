//! `run --watch DIR`: frames that another program writes into a folder,
//! slowly and some in pieces, each read once complete, in order.

mod common;

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Frames written into the folder.
const FRAMES: usize = 40;

#[test]
fn a_folder_filled_frame_by_frame_gives_every_frame_once_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let watched = dir.path().to_path_buf();
    let child = Command::new(common::bin())
        .args(["run", "--watch", &watched.display().to_string(), "--quiet"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let writer = std::thread::spawn(move || {
        for t in 0..FRAMES {
            let bytes = common::ply_ascii(&common::tripod(1500 + t, 0.004 * t as f64));
            let path = watched.join(format!("frame_{t}.ply"));
            if t % 3 == 0 {
                // In three pieces, with pauses shorter than the settle time.
                let mut f = std::fs::File::create(&path).unwrap();
                for piece in bytes.chunks(bytes.len() / 3 + 1) {
                    f.write_all(piece).unwrap();
                    f.flush().unwrap();
                    std::thread::sleep(Duration::from_millis(60));
                }
            } else if t % 3 == 1 {
                // Renamed into place once written.
                let tmp = watched.join(format!("frame_{t}.part"));
                std::fs::write(&tmp, &bytes).unwrap();
                std::fs::rename(&tmp, &path).unwrap();
            } else {
                std::fs::write(&path, &bytes).unwrap();
            }
            std::thread::sleep(Duration::from_millis(40));
        }
        std::fs::write(watched.join("END"), b"").unwrap();
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let events = common::events(&out);
    assert_eq!(common::check_accounting(&events), FRAMES);
    let finals = common::finals(&events);
    assert_eq!(finals.len(), FRAMES);
    // No frame read half-written (no error events), and frame k is the
    // file frame_k (natural order, not the order of the names as text):
    // its point count says so.
    assert!(common::of_type(&events, "error").is_empty());
    for e in &finals {
        let k = e["frame"].as_u64().unwrap();
        assert_eq!(e["points"].as_u64(), Some(1500 + k), "frame {k}");
    }
    eprintln!(
        "watch: {} frames written, {} finals, in order",
        FRAMES,
        finals.len()
    );
}

#[test]
fn a_watch_ends_after_its_timeout_and_a_broken_file_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    for t in 0..3 {
        common::write(
            dir.path(),
            &format!("f{t}.xyz"),
            &common::xyz(&common::tripod(800, 0.0)),
        );
    }
    common::write(
        dir.path(),
        "f3.ply",
        b"ply\nformat ascii 1.0\nelement vertex 5\n",
    );
    let out = common::run(
        &[
            "run",
            "--watch",
            &dir.path().display().to_string(),
            "--watch-timeout",
            "1",
            "--quiet",
        ],
        &[],
    );
    assert_eq!(out.status.code(), Some(1), "one frame failed");
    let events = common::events(&out);
    assert_eq!(common::check_accounting(&events), 4);
    let errors = common::of_type(&events, "error");
    assert_eq!(errors.len(), 1);
    assert!(errors[0]["source"].as_str().unwrap().ends_with("f3.ply"));
}
