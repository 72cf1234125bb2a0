//! End-to-end: every input format and source, through the binary.

mod common;
use common::*;

fn skeleton_count(args: &[&str], stdin: &[u8]) -> (usize, Vec<serde_json::Value>) {
    let out = run(args, stdin);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ev = events(&out);
    let n = check_accounting(&ev);
    (n, ev)
}

#[test]
fn every_file_format_gives_a_skeleton() {
    let dir = tempfile::tempdir().unwrap();
    let pts = tripod(3000, 0.0);
    let files = [
        write(dir.path(), "a.ply", &ply_ascii(&pts)),
        write(dir.path(), "le.ply", &ply_binary(&pts, false, false)),
        write(dir.path(), "be.ply", &ply_binary(&pts, true, false)),
        write(dir.path(), "le64.ply", &ply_binary(&pts, false, true)),
        write(dir.path(), "be64.ply", &ply_binary(&pts, true, true)),
        write(dir.path(), "p.xyz", &xyz(&pts)),
        write(
            dir.path(),
            "m.obj",
            format!(
                "# obj\n{}f 1 2 3\n",
                String::from_utf8(xyz(&pts))
                    .unwrap()
                    .lines()
                    .map(|l| format!("v {l}\n"))
                    .collect::<String>()
            )
            .as_bytes(),
        ),
        write(
            dir.path(),
            "m.off",
            format!(
                "OFF\n{} 0 0\n{}",
                pts.len(),
                String::from_utf8(xyz(&pts)).unwrap()
            )
            .as_bytes(),
        ),
    ];
    // Unrelated frames: each gets its complete skeleton on its own.
    let args: Vec<String> = ["run", "--mode", "independent"]
        .iter()
        .map(|s| s.to_string())
        .chain(files.iter().map(|p| p.display().to_string()))
        .collect();
    let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let (n, ev) = skeleton_count(&args, b"");
    assert_eq!(n, files.len());
    let sk = finals(&ev);
    assert_eq!(sk.len(), files.len());
    for s in &sk {
        assert_eq!(s["points"], 3000, "every point read: {s}");
        assert!(s["nodes"].as_array().unwrap().len() >= 3, "{s}");
    }
}

#[test]
fn directory_is_read_in_natural_order() {
    let dir = tempfile::tempdir().unwrap();
    for k in [10, 2, 1] {
        write(
            dir.path(),
            &format!("frame_{k}.ply"),
            &ply_binary(&tripod(2000, 10.0 * k as f64), false, false),
        );
    }
    write(dir.path(), "notes.txt.bak", b"ignored");
    let d = dir.path().display().to_string();
    let (n, ev) = skeleton_count(&["run", "--mode", "independent", &d], b"");
    assert_eq!(n, 3);
    let mean_x: Vec<f64> = finals(&ev)
        .iter()
        .map(|s| {
            let nodes = s["nodes"].as_array().unwrap();
            nodes.iter().map(|p| p[0].as_f64().unwrap()).sum::<f64>() / nodes.len() as f64
        })
        .collect();
    assert!(
        mean_x[0] < 15.0 && mean_x[1] > 15.0 && mean_x[1] < 25.0 && mean_x[2] > 95.0,
        "{mean_x:?}"
    );
}

#[test]
fn stdin_ply_and_xyz_streams() {
    let mut ply = Vec::new();
    let mut xyzs = Vec::new();
    for k in 0..4 {
        let pts = tripod(2000 + 100 * k, k as f64);
        if k % 2 == 0 {
            ply.extend(ply_binary(&pts, false, false));
        } else {
            ply.extend(ply_ascii(&pts));
        }
        xyzs.extend(xyz(&pts));
        xyzs.extend(b"\n");
    }
    let (n, ev) = skeleton_count(&["run", "-"], &ply);
    assert_eq!(n, 4);
    assert_eq!(finals(&ev).len(), 4);
    let (n, _) = skeleton_count(&["run", "-"], &xyzs);
    assert_eq!(n, 4);
}

#[test]
fn out_dir_writes_ply_and_obj_skeletons() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(
        dir.path(),
        "a.ply",
        &ply_binary(&tripod(2000, 0.0), false, false),
    );
    for (fmt, ext, marker) in [("ply", "ply", "element edge"), ("obj", "obj", "\nl ")] {
        let out_dir = dir.path().join(format!("out_{fmt}"));
        let out = run(
            &[
                "run",
                f.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
                "--out-format",
                fmt,
            ],
            b"",
        );
        assert!(out.status.success());
        let text = std::fs::read_to_string(out_dir.join(format!("frame_0000.{ext}"))).unwrap();
        assert!(text.contains(marker), "{text}");
    }
}
