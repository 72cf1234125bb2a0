//! End-to-end in a real browser: headless Chromium opens the live view of
//! a served run and takes screenshots; the skeleton must be drawn over the
//! points, orange (forward) while the segment is open, blue (final) after
//! the run, and the error of a broken frame listed. Needs Debian's
//! `chromium` and `chromium-driver` (`.ci/run` installs them; other
//! binaries can be named in `SKELSTREAM_CHROMIUM` and
//! `SKELSTREAM_CHROMEDRIVER`).

mod common;
use common::live::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The page's colours (viewer.js `COLOR`).
const POINTS: [u8; 3] = [0x8a, 0x8f, 0x98];
const FORWARD: [u8; 3] = [0xff, 0x8c, 0x1a];
const FINAL: [u8; 3] = [0x33, 0xb5, 0xff];
/// A frame whose body is cut short: an `error` event, and the stream goes
/// on with the next frame.
const BROKEN: &[u8] = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n\
    property float y\nproperty float z\nend_header\n1 2\n";
/// The frame after which the feed waits for the live screenshot.
const HELD_AFTER: usize = 25;
/// The screenshot's size.
const WIDTH: u32 = 1000;
const HEIGHT: u32 = 700;

fn chromium() -> PathBuf {
    find(
        "SKELSTREAM_CHROMIUM",
        &["chromium", "chromium-browser", "google-chrome"],
    )
}

fn chromedriver() -> PathBuf {
    find("SKELSTREAM_CHROMEDRIVER", &["chromedriver"])
}

/// The program named by the environment variable `var`, else the first of
/// `names` on the PATH.
fn find(var: &str, names: &[&str]) -> PathBuf {
    if let Some(p) = std::env::var_os(var) {
        return p.into();
    }
    for name in names {
        for dir in std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()) {
            let p = dir.join(name);
            if p.is_file() {
                return p;
            }
        }
    }
    panic!(
        "the browser test needs {}: `apt-get install chromium chromium-driver` (.ci/run \
         does it), or name it in {var}",
        names[0]
    );
}

/// A headless Chromium driven over WebDriver (chromedriver's HTTP API).
struct Browser {
    driver: std::process::Child,
    port: u16,
    session: String,
}

impl Browser {
    fn start(profile: &Path) -> Browser {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let driver = Command::new(chromedriver())
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver");
        let mut browser = Browser {
            driver,
            port,
            session: String::new(),
        };
        let start = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(start.elapsed() < Duration::from_secs(30), "chromedriver");
            std::thread::sleep(Duration::from_millis(50));
        }
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--hide-scrollbars",
            &format!("--window-size={WIDTH},{HEIGHT}"),
            &format!("--user-data-dir={}", profile.display()),
        ];
        let caps = serde_json::json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": chromium(), "args": args},
        }}});
        let v = browser.call("POST", "/session", Some(caps));
        browser.session = v["sessionId"].as_str().expect("a session").to_string();
        browser
    }

    /// One WebDriver command; its `value`.
    fn call(&self, method: &str, path: &str, body: Option<serde_json::Value>) -> serde_json::Value {
        let body = body.map(|b| b.to_string()).unwrap_or_default();
        let mut s = std::net::TcpStream::connect(("127.0.0.1", self.port)).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nContent-Type: application/json\r\n\
             Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
            self.port,
            body.len()
        )
        .unwrap();
        // chromedriver keeps the connection open: the body is read by its
        // Content-Length.
        let (_, body) = read_response(&mut s);
        let v: serde_json::Value = serde_json::from_slice(&body)
            .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&body)));
        assert!(v["value"]["error"].is_null(), "{method} {path}: {v}");
        v["value"].clone()
    }

    fn session(&self, what: &str) -> String {
        format!("/session/{}/{what}", self.session)
    }

    fn open(&self, url: &str) {
        self.call(
            "POST",
            &self.session("url"),
            Some(serde_json::json!({ "url": url })),
        );
    }

    /// The text of the page's element `id`.
    fn text(&self, id: &str) -> String {
        let script = serde_json::json!({
            "script": "return document.getElementById(arguments[0]).textContent",
            "args": [id],
        });
        let v = self.call("POST", &self.session("execute/sync"), Some(script));
        v.as_str().unwrap_or_default().to_string()
    }

    /// The page's status panel.
    fn status(&self) -> String {
        self.text("status")
    }

    /// Waits until the status panel shows `wanted`; the status.
    fn wait_for(&self, wanted: &str) -> String {
        self.wait_until(wanted, |s| s.contains(wanted))
    }

    /// Waits until the status panel passes `test` (`what` says what for the
    /// failure); the status.
    fn wait_until(&self, what: &str, test: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        loop {
            let status = self.status();
            if test(&status) {
                return status;
            }
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "the page never showed {what}: {status}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn screenshot(&self) -> image::RgbImage {
        let v = self.call("GET", &self.session("screenshot"), None);
        let png = base64(v.as_str().expect("base64"));
        image::load_from_memory(&png).expect("a PNG").to_rgb8()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let path = format!("/session/{}", self.session);
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                self.call("DELETE", &path, None)
            }));
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

/// Standard base64 to bytes.
fn base64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let digits: Vec<u8> = text
        .bytes()
        .filter(|&c| c != b'=' && c != b'\n')
        .map(value)
        .collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        let n = chunk.iter().fold(0u32, |n, &d| (n << 6) | d as u32) << (6 * (4 - chunk.len()));
        out.extend(&n.to_be_bytes()[1..chunk.len()]);
    }
    out
}

fn near(p: &image::Rgb<u8>, c: [u8; 3], tolerance: i32) -> bool {
    p.0.iter()
        .zip(c)
        .all(|(&a, b)| (a as i32 - b as i32).abs() <= tolerance)
}

/// Pixels of colour `c` inside the box of the points' pixels (the shape),
/// and how many points' pixels there are.
fn skeleton_pixels(img: &image::RgbImage, c: [u8; 3]) -> (usize, usize) {
    let grey: Vec<(u32, u32)> = img
        .enumerate_pixels()
        .filter(|(_, _, p)| near(p, POINTS, 8))
        .map(|(x, y, _)| (x, y))
        .collect();
    if grey.is_empty() {
        return (0, 0);
    }
    let (x0, x1) = (
        grey.iter().map(|p| p.0).min().unwrap(),
        grey.iter().map(|p| p.0).max().unwrap(),
    );
    let (y0, y1) = (
        grey.iter().map(|p| p.1).min().unwrap(),
        grey.iter().map(|p| p.1).max().unwrap(),
    );
    let inside = img
        .enumerate_pixels()
        .filter(|(x, y, p)| (x0..=x1).contains(x) && (y0..=y1).contains(y) && near(p, c, 40))
        .count();
    (inside, grey.len())
}

#[test]
fn the_page_draws_the_skeleton_over_the_points() {
    let dir = tempfile::tempdir().unwrap();
    let n = 40;
    let seq = walker(dir.path(), n, 4000);
    let mut served = serve(
        &[
            "run",
            "-",
            "--serve",
            "127.0.0.1:0",
            "--serve-linger",
            "120",
            "--quiet",
        ],
        Stdio::piped(),
    );
    let url = format!("http://{}/", served.addr);
    // The page first, then the frames at 10 a second, held back after
    // frame 25 until the live screenshot is taken: the first segment (key
    // frames 0 and 30) stays open, and every skeleton shown is a forward
    // one. One broken frame (stdin#21: a body cut short) after frame 20.
    let browser = Browser::start(&dir.path().join("profile"));
    browser.open(&url);
    browser.wait_for("receiving");
    let mut stdin = served.child.stdin.take().unwrap();
    let files: Vec<PathBuf> = (0..n)
        .map(|k| seq.join("frames").join(format!("frame_{k:04}.ply")))
        .collect();
    let (go_on, held) = std::sync::mpsc::channel::<()>();
    let feeder = std::thread::spawn(move || {
        let start = Instant::now();
        for (k, f) in files.iter().enumerate() {
            if k == HELD_AFTER + 1 {
                held.recv().unwrap();
            }
            let due = Duration::from_millis(100 * k as u64);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            stdin.write_all(&std::fs::read(f).unwrap()).unwrap();
            if k == 20 {
                stdin.write_all(BROKEN).unwrap();
            }
        }
    });
    let read = n + 1;
    // The run's stdout up to its summary (the server lingers after it).
    let stdout = std::io::BufReader::new(served.child.stdout.take().unwrap());
    let run_events = std::thread::spawn(move || {
        use std::io::BufRead;
        stdout
            .lines()
            .map(Result::unwrap)
            .find(|l| l.contains(r#""type":"summary""#))
    });
    // A forward skeleton of a frame after the broken one.
    let status = browser.wait_until("a forward skeleton after frame 21", |s| {
        s.split("showing frame ")
            .nth(1)
            .and_then(|r| r.split_once(": forward"))
            .and_then(|(f, _)| f.parse::<usize>().ok())
            .is_some_and(|f| f > 21)
    });
    let live = browser.screenshot();
    go_on.send(()).unwrap();
    let (orange, grey) = skeleton_pixels(&live, FORWARD);
    assert!(grey > 500, "no points drawn ({grey} pixels): {status}");
    assert!(
        orange > 100,
        "no forward skeleton drawn ({orange} pixels): {status}"
    );
    // After the run: every frame has its final skeleton.
    feeder.join().unwrap();
    let summary = run_events.join().unwrap().expect("the run's summary");
    assert!(
        summary.contains(&format!(r#""frames":{read},"errors":1"#)),
        "{summary}"
    );
    let status = browser.wait_for(&format!("run finished: {read} frames, 1 errors"));
    let status = if status.contains(": final") {
        status
    } else {
        browser.wait_for(": final")
    };
    let done = browser.screenshot();
    let (blue, grey) = skeleton_pixels(&done, FINAL);
    assert!(grey > 500, "no points drawn ({grey} pixels): {status}");
    assert!(
        blue > 100,
        "no final skeleton drawn ({blue} pixels): {status}"
    );
    assert!(status.contains(&format!("frames {read} kept")), "{status}");
    assert!(status.contains("errors 1"), "{status}");
    let errors = browser.text("errors");
    assert!(errors.contains("frame 21 stdin#21: "), "{errors:?}");
    if let Some(keep) = std::env::var_os("SKELSTREAM_KEEP_SCREENSHOTS") {
        live.save(Path::new(&keep).join("live.png")).unwrap();
        done.save(Path::new(&keep).join("final.png")).unwrap();
    }
}
