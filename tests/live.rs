//! End-to-end: the live view (`run --serve`, `view`): what it serves and
//! refuses, its event stream during a run, and a stalled page.

mod common;
use common::live::*;
use common::*;
use std::collections::BTreeMap;
use std::io::Write;
use std::process::Stdio;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The timed test here runs alone.
static SERIAL: Mutex<()> = Mutex::new(());

/// Binary PLY frames of a synthetic walker.
fn ply_frames(n: usize, points: usize) -> Vec<Vec<u8>> {
    use skelstream::lab::synth::{stream_frames, Shape, SynthOptions};
    let options = SynthOptions {
        frames: n,
        points,
        ..Default::default()
    };
    stream_frames(Shape::Walker, &options)
}

#[test]
fn view_serves_its_page_and_stream_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let seq = walker(dir.path(), 8, 3000);
    let frames = seq.join("frames");
    let events = dir.path().join("run.ndjson");
    let out = succeed(["run", frames.to_str().unwrap(), "--quiet"]);
    std::fs::write(&events, &out.stdout).unwrap();
    let served = serve(
        &[
            "view",
            events.to_str().unwrap(),
            "--frames",
            frames.to_str().unwrap(),
            "--serve",
            "127.0.0.1:0",
            "--serve-for",
            "60",
        ],
        Stdio::null(),
    );
    let addr = served.addr;
    let (status, page) = get(addr, "/");
    assert_eq!(status, 200);
    assert!(String::from_utf8_lossy(&page).contains("/viewer.js"));
    for path in [
        "/index.html",
        "/viewer.js",
        "/three/three.module.js",
        "/three/OrbitControls.js",
        "/three/LICENSE",
    ] {
        assert_eq!(get(addr, path).0, 200, "{path}");
    }
    let cargo_toml = format!("{}/Cargo.toml", env!("CARGO_MANIFEST_DIR"));
    for path in [
        "/../Cargo.toml",
        "/../../../../etc/passwd",
        "/%2e%2e/Cargo.toml",
        "/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
        "/..%2fCargo.toml",
        "/three/../../Cargo.toml",
        "/three/..%5c..%5cCargo.toml",
        "/etc/passwd",
        "//etc/passwd",
        cargo_toml.as_str(),
        "/src/lib.rs",
        "/three/",
        "http://127.0.0.1/etc/passwd",
    ] {
        assert_eq!(get(addr, path).0, 404, "{path}");
    }
    let host = format!("127.0.0.1:{}", addr.port());
    assert_eq!(request(addr, "POST", "/", &host).0, 405);
    assert_eq!(request(addr, "PUT", "/viewer.js", &host).0, 405);
    assert_eq!(request(addr, "DELETE", "/events", &host).0, 405);
    let (status, body) = request(addr, "HEAD", "/", &host);
    assert_eq!((status, body.len()), (200, 0));
    // Another site's name for this machine (DNS rebinding).
    assert_eq!(request(addr, "GET", "/", "evil.example:80").0, 403);
    assert_eq!(
        request(addr, "GET", "/", &format!("localhost:{}", addr.port())).0,
        200
    );

    // The stream: every frame's points and final skeleton, then the summary.
    let mut points = 0;
    let mut finals = 0;
    let mut stream = EventStream::open(addr);
    let hello = stream.next().expect("a hello");
    assert_eq!(
        (&hello["type"], &hello["replay"]),
        (&"hello".into(), &true.into())
    );
    for m in stream {
        match (m["type"].as_str().unwrap(), m["stage"].as_str()) {
            ("points", _) => {
                points += 1;
                let n = m["points"].as_array().unwrap().len();
                assert!(n > 1000 && n <= 3000, "{n} points");
            }
            ("skeleton", Some("final")) => finals += 1,
            ("summary", _) => break,
            _ => {}
        }
    }
    assert_eq!((points, finals), (8, 8));
}

#[test]
fn a_remote_address_needs_its_flag() {
    let out = run(&["run", "-", "--serve", "0.0.0.0:0", "--quiet"], b"");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--serve-remote"), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn events_arrive_while_frames_are_still_being_read() {
    let _one = SERIAL.lock();
    let n = 40;
    let data = ply_frames(n, 6000);
    let mut served = serve(
        &["run", "-", "--serve", "127.0.0.1:0", "--quiet"],
        Stdio::piped(),
    );
    let stream = EventStream::open(served.addr);
    // Frames at 10 a second, after the page has connected.
    let mut stdin = served.child.stdin.take().unwrap();
    let last_written: Arc<Mutex<Option<Instant>>> = Arc::default();
    let lw = last_written.clone();
    let feeder = std::thread::spawn(move || {
        let start = Instant::now();
        for (k, f) in data.iter().enumerate() {
            let due = Duration::from_millis(100 * k as u64);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            if k + 1 == data.len() {
                *lw.lock().unwrap() = Some(Instant::now());
            }
            stdin.write_all(f).unwrap();
        }
    });
    let stdout = served.child.stdout.take().unwrap();
    let run_events = std::thread::spawn(move || std::io::read_to_string(stdout).unwrap());
    // For each kind of message, how many came before the last frame was
    // written.
    let mut before_last: BTreeMap<String, usize> = BTreeMap::new();
    let mut all: BTreeMap<String, usize> = BTreeMap::new();
    for m in stream {
        let kind = format!(
            "{} {}",
            m["type"].as_str().unwrap(),
            m["stage"].as_str().unwrap_or("")
        );
        *all.entry(kind.clone()).or_default() += 1;
        if last_written.lock().unwrap().is_none() {
            *before_last.entry(kind).or_default() += 1;
        }
        if m["type"] == "summary" {
            break;
        }
    }
    feeder.join().unwrap();
    let stdout = run_events.join().unwrap();
    let count = |m: &BTreeMap<String, usize>, k: &str| m.get(k).copied().unwrap_or(0);
    assert!(count(&before_last, "points ") >= n / 2, "{before_last:?}");
    assert!(
        count(&before_last, "skeleton forward") >= n / 4,
        "{before_last:?}"
    );
    assert_eq!(count(&all, "points "), n, "{all:?}");
    assert_eq!(count(&all, "skeleton final"), n, "{all:?}");
    // stdout has the run's events as without the live view.
    let finals_out = stdout
        .lines()
        .filter(|l| l.contains(r#""stage":"final""#))
        .count();
    assert_eq!(finals_out, n);
}

/// `stdout` with each summary's `seconds` taken out, lines sorted (the
/// threads interleave forward and final events differently from run to
/// run).
fn comparable(stdout: &str) -> Vec<String> {
    let mut lines: Vec<String> = stdout
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            if v["type"] == "summary" {
                v["seconds"] = serde_json::Value::Null;
            }
            v.to_string()
        })
        .collect();
    lines.sort();
    lines
}

/// Runs `run -` on `data` fed as fast as it is taken, without the live
/// view or with it and a stalled page; stdout, seconds and stderr.
fn timed(data: &[Vec<u8>], stalled_page: bool) -> (String, f64, String) {
    if !stalled_page {
        let mut child = std::process::Command::new(bin())
            .args(["run", "-", "--quiet"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let (stdout, seconds) = feed(&mut child, data);
        return (stdout, seconds, String::new());
    }
    let mut served = serve(
        &["run", "-", "--quiet", "--serve", "127.0.0.1:0"],
        Stdio::piped(),
    );
    // A page that asks for the stream and never reads it, with a small
    // receive buffer so that the server's writes block soon.
    let page = std::net::TcpStream::connect(served.addr).unwrap();
    shrink_receive_buffer(&page);
    write!(&page, "GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let (stdout, seconds) = feed(&mut served.child, data);
    // Every line, up to the end of stderr.
    let stderr: Vec<String> = served.stderr.iter().collect();
    drop(page);
    (stdout, seconds, stderr.join("\n"))
}

/// Feeds `data` to `child` as fast as it takes it and reads its stdout to
/// the end; stdout and the seconds from the first write to the summary
/// line (the run, not the process's exit); it asserts that the process
/// ends within [`EXIT_AFTER_SUMMARY`] of its summary.
fn feed(child: &mut std::process::Child, data: &[Vec<u8>]) -> (String, f64) {
    use std::io::BufRead;
    let mut stdin = child.stdin.take().unwrap();
    let frames = data.to_vec();
    let start = Instant::now();
    let feeder = std::thread::spawn(move || {
        for f in &frames {
            stdin.write_all(f).unwrap();
        }
    });
    let mut stdout = String::new();
    let mut seconds = None;
    for line in std::io::BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        if line.contains(r#""type":"summary""#) {
            seconds = Some(start.elapsed().as_secs_f64());
        }
        stdout += &line;
        stdout.push('\n');
    }
    let seconds = seconds.expect("a summary");
    feeder.join().unwrap();
    assert!(child.wait().unwrap().success());
    let exit = start.elapsed().as_secs_f64() - seconds;
    assert!(
        exit < EXIT_AFTER_SUMMARY,
        "the process ended {exit:.1} s after its summary"
    );
    (stdout, seconds)
}

/// Seconds a run may take to end after its summary: a stalled page is not
/// waited for (the shutdown's grace is for pages that keep up).
const EXIT_AFTER_SUMMARY: f64 = 1.5;

fn shrink_receive_buffer(s: &std::net::TcpStream) {
    use std::os::fd::AsRawFd;
    let size: libc::c_int = 4096;
    // SAFETY: a valid socket descriptor and a c_int option value of the
    // size given.
    let r = unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&size as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    assert_eq!(r, 0);
}

#[test]
fn a_stalled_page_neither_slows_nor_changes_the_run() {
    let _one = SERIAL.lock();
    // About 90 kB of points a frame on the stream, 18 MB in all: more than
    // the page's queue (256 messages, about 70 frames) and the sender's
    // socket buffer (at most 4 MB) hold.
    let data = ply_frames(200, skelstream::output::live::hub::LIVE_POINTS);
    let mut tries = Vec::new();
    // A wall-clock comparison on a shared machine: up to three tries.
    for _ in 0..3 {
        let (plain, plain_s, _) = timed(&data, false);
        let (stalled, stalled_s, stderr) = timed(&data, true);
        assert_eq!(
            comparable(&plain),
            comparable(&stalled),
            "the output changed"
        );
        let dropped: u64 = stderr
            .split(" messages dropped")
            .next()
            .and_then(|s| s.rsplit(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no live view line in {stderr}"));
        assert!(dropped > 0, "the page was not stalled: {stderr}");
        eprintln!("{plain_s:.2} s without the live view, {stalled_s:.2} s with a stalled page");
        if stalled_s <= 1.25 * plain_s + 1.0 {
            return;
        }
        tries.push(format!(
            "{plain_s:.1} s without, {stalled_s:.1} s with a stalled page"
        ));
    }
    panic!("slower with a stalled page: {}", tries.join("; "));
}
