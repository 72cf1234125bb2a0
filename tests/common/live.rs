//! Helpers for the live view's tests: a served run, raw HTTP requests, and
//! a reader of the event stream.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Child, ChildStderr, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// A `skelstream` process serving a live view.
pub struct Served {
    pub child: Child,
    pub addr: SocketAddr,
    /// Its stderr lines after the address, as they come.
    pub stderr: mpsc::Receiver<String>,
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the binary with `args` (which give `--serve 127.0.0.1:0` or
/// `view`) and waits for the address it prints.
pub fn serve(args: &[&str], stdin: Stdio) -> Served {
    let mut child = Command::new(super::bin())
        .args(args)
        .env("RUST_LOG", "warn")
        .stdin(stdin)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn skelstream");
    let (tx, stderr) = mpsc::channel();
    let lines = BufReader::new(child.stderr.take().unwrap()).lines();
    forward(lines, tx);
    // Killed and waited for on a panic below, by its Drop.
    let mut served = Served {
        child,
        addr: ([0, 0, 0, 0], 0).into(),
        stderr,
    };
    let start = Instant::now();
    loop {
        let line = served
            .stderr
            .recv_timeout(Duration::from_secs(30))
            .expect("the live view's address on stderr");
        if let Some(url) = line.split("live view at http://").nth(1) {
            served.addr = url.trim_end_matches('/').parse().expect("an address");
            return served;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "no address");
    }
}

fn forward(lines: std::io::Lines<BufReader<ChildStderr>>, tx: mpsc::Sender<String>) {
    std::thread::spawn(move || {
        for line in lines.map_while(Result::ok) {
            if tx.send(line).is_err() {
                return;
            }
        }
    });
}

/// A raw request: `target` as it is (no normalisation), `host` as the
/// `Host` header. The status code and body.
pub fn request(addr: SocketAddr, method: &str, target: &str, host: &str) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "{method} {target} HTTP/1.1\r\nHost: {host}\r\n\r\n").unwrap();
    read_response(&mut s)
}

/// Reads one HTTP response from `s`: its status and its body, which is
/// `Content-Length` bytes, or what came before the connection closed when
/// it closes first (a `HEAD` answer) or there is no length.
pub fn read_response(s: &mut TcpStream) -> (u16, Vec<u8>) {
    let mut all = Vec::new();
    let mut buf = [0u8; 64 * 1024];
    let mut head: Option<(usize, u16, Option<usize>)> = None;
    loop {
        if let Some((at, _, Some(length))) = head {
            if all.len() >= at + length {
                all.truncate(at + length);
                break;
            }
        }
        let n = s.read(&mut buf).unwrap_or(0);
        if n == 0 {
            break;
        }
        all.extend_from_slice(&buf[..n]);
        if head.is_none() {
            if let Some(end) = all.windows(4).position(|w| w == b"\r\n\r\n") {
                let text = String::from_utf8_lossy(&all[..end]).to_ascii_lowercase();
                let status = text
                    .split(' ')
                    .nth(1)
                    .and_then(|c| c.parse().ok())
                    .expect("a status");
                let length = text
                    .lines()
                    .find_map(|l| l.strip_prefix("content-length:"))
                    .and_then(|v| v.trim().parse().ok());
                head = Some((end + 4, status, length));
            }
        }
    }
    let (at, status, _) = head.expect("a response head");
    (status, all[at..].to_vec())
}

/// `GET path` on the loopback host.
pub fn get(addr: SocketAddr, path: &str) -> (u16, Vec<u8>) {
    request(addr, "GET", path, &format!("127.0.0.1:{}", addr.port()))
}

/// The event stream of a served run, message by message.
pub struct EventStream {
    lines: std::io::Lines<BufReader<TcpStream>>,
}

impl EventStream {
    /// Connects to `/events` and reads past the response head.
    pub fn open(addr: SocketAddr) -> Self {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
        write!(s, "GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").unwrap();
        let mut lines = BufReader::new(s).lines();
        let status = lines.next().unwrap().unwrap();
        assert!(status.starts_with("HTTP/1.1 200"), "{status}");
        for line in lines.by_ref() {
            if line.unwrap().is_empty() {
                break;
            }
        }
        EventStream { lines }
    }
}

impl Iterator for EventStream {
    type Item = serde_json::Value;

    /// The next message's JSON; `None` when the stream ends.
    fn next(&mut self) -> Option<serde_json::Value> {
        for line in self.lines.by_ref() {
            let line = line.ok()?;
            if let Some(data) = line.strip_prefix("data: ") {
                return Some(serde_json::from_str(data).expect("a JSON message"));
            }
        }
        None
    }
}

/// A synthetic walker written as a sequence (frames and gt.json) in `dir`.
pub fn walker(dir: &std::path::Path, frames: usize, points: usize) -> std::path::PathBuf {
    let seq = dir.join("walker");
    super::succeed([
        "synth",
        "walker",
        seq.to_str().unwrap(),
        "--frames",
        &frames.to_string(),
        "--points",
        &points.to_string(),
    ]);
    seq
}
