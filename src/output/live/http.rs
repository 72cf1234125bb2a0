//! The little HTTP/1.1 the live view speaks: one `GET` (or `HEAD`) a
//! connection, answered from a fixed table of pages ([`super::page`]) or
//! with the event stream, then closed.
//!
//! A request's path is only ever compared with the table's names; nothing
//! of it reaches the file system, so `/../`, encoded traversals and
//! absolute paths are just names that are not in the table (404).

use super::hub::{Hub, Message};
use super::page;
use std::io::{self, BufWriter, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, Weak};
use std::time::{Duration, Instant};

/// Longest request head read (request line and headers).
const MAX_HEAD: usize = 8 * 1024;
/// How long a client may take to send its whole request head.
const READ_TIMEOUT: Duration = Duration::from_secs(5);
/// How long one write to a client may block before the client is dropped
/// (its page reconnects and catches up from the kept frames).
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(20);
/// A comment line sent when nothing else was, so that a closed page is
/// noticed and proxies keep the stream open.
const KEEPALIVE: Duration = Duration::from_secs(5);
/// How long a page waits before reconnecting (the SSE `retry` field, ms).
const RETRY_MS: u32 = 1000;

/// A parsed request line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    /// `GET` or `HEAD` (others are answered 405).
    pub method: String,
    /// The path, without the query string.
    pub path: String,
    /// The `Host` header, when there is one.
    pub host: Option<String>,
}

/// Parses a request head (up to the blank line). `None` when it is not
/// HTTP.
pub fn parse_request(head: &str) -> Option<Request> {
    let mut lines = head.split("\r\n");
    let mut parts = lines.next()?.split(' ');
    let (method, target, version) = (parts.next()?, parts.next()?, parts.next()?);
    if !version.starts_with("HTTP/1.") || parts.next().is_some() {
        return None;
    }
    let path = target.split(['?', '#']).next().unwrap_or("").to_string();
    let host = lines
        .filter_map(|l| l.split_once(':'))
        .find(|(name, _)| name.trim().eq_ignore_ascii_case("host"))
        .map(|(_, v)| v.trim().to_string());
    Some(Request {
        method: method.to_string(),
        path,
        host,
    })
}

/// Whether a `Host` header names this machine's loopback: a page served
/// on 127.0.0.1 answers only requests addressed to it, so that another
/// site cannot read the stream through a name that resolves to 127.0.0.1
/// (DNS rebinding).
pub fn is_loopback_host(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        Some(v6) => v6.split(']').next().unwrap_or(""),
        None => host.rsplit_once(':').map_or(host, |(h, _)| h),
    };
    name.eq_ignore_ascii_case("localhost")
        || name
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// The event streams being written, so that a shutdown can end those of
/// stalled pages at once instead of waiting out their blocked writes.
#[derive(Default)]
pub struct Streams {
    /// Each stream's socket and its page's `behind` flag (gone when the
    /// page's thread has ended).
    open: Mutex<Vec<(TcpStream, Weak<AtomicBool>)>>,
}

impl Streams {
    fn add(&self, socket: &TcpStream, behind: &std::sync::Arc<AtomicBool>) {
        let Ok(socket) = socket.try_clone() else {
            return;
        };
        let mut open = self.open.lock().unwrap_or_else(|e| e.into_inner());
        open.retain(|(_, b)| b.strong_count() > 0);
        open.push((socket, std::sync::Arc::downgrade(behind)));
    }

    /// Streams still written, and how many of them are behind (their pages
    /// missed messages: stalled or slow).
    pub fn open_and_behind(&self) -> (usize, usize) {
        let open = self.open.lock().unwrap_or_else(|e| e.into_inner());
        let live: Vec<_> = open.iter().filter_map(|(_, b)| b.upgrade()).collect();
        let behind = live.iter().filter(|b| b.load(Ordering::SeqCst)).count();
        (live.len(), behind)
    }

    /// Ends every stream still written: a write blocked on a stalled page
    /// returns at once.
    pub fn shut_down(&self) {
        let open = self.open.lock().unwrap_or_else(|e| e.into_inner());
        for (socket, behind) in open.iter() {
            if behind.strong_count() > 0 {
                let _ = socket.shutdown(Shutdown::Both);
            }
        }
    }
}

/// Serves one connection.
pub fn serve_connection(mut stream: TcpStream, hub: &Hub, streams: &Streams, bound: SocketAddr) {
    let _ = stream.set_write_timeout(Some(WRITE_TIMEOUT));
    let _ = stream.set_nodelay(true);
    let Some(head) = read_head(&mut stream) else {
        let _ = respond(&mut stream, 400, "text/plain", b"bad request\n", true);
        return;
    };
    let Some(req) = parse_request(&head) else {
        let _ = respond(&mut stream, 400, "text/plain", b"bad request\n", true);
        return;
    };
    let with_body = req.method == "GET";
    if !with_body && req.method != "HEAD" {
        let _ = respond(&mut stream, 405, "text/plain", b"only GET\n", true);
        return;
    }
    let host_ok = !bound.ip().is_loopback() || req.host.as_deref().is_none_or(is_loopback_host);
    if !host_ok {
        let _ = respond(&mut stream, 403, "text/plain", b"wrong host\n", with_body);
        return;
    }
    if req.path == page::EVENTS {
        if with_body {
            stream_events(stream, hub, streams);
        } else {
            let _ = respond_head(&mut stream, 200, "text/event-stream", None);
        }
        return;
    }
    let _ = match page::asset(&req.path) {
        Some(a) => respond(&mut stream, 200, a.content_type, a.body, with_body),
        None => respond(&mut stream, 404, "text/plain", b"not found\n", with_body),
    };
}

/// Answers a connection the server has no room for.
pub fn refuse(mut stream: TcpStream) {
    let _ = stream.set_write_timeout(Some(READ_TIMEOUT));
    let _ = respond(&mut stream, 503, "text/plain", b"busy\n", true);
}

/// Reads up to the blank line that ends a request head, within
/// [`READ_TIMEOUT`] for the whole head (a client that trickles its bytes
/// does not hold the connection longer).
fn read_head(stream: &mut TcpStream) -> Option<String> {
    let deadline = Instant::now() + READ_TIMEOUT;
    let mut head = Vec::new();
    let mut buf = [0u8; 1024];
    while !head.windows(4).any(|w| w == b"\r\n\r\n") {
        let left = deadline.checked_duration_since(Instant::now())?;
        if head.len() > MAX_HEAD || left.is_zero() {
            return None;
        }
        stream.set_read_timeout(Some(left)).ok()?;
        let n = stream.read(&mut buf).ok()?;
        if n == 0 {
            return None;
        }
        head.extend_from_slice(&buf[..n]);
    }
    let end = head.windows(4).position(|w| w == b"\r\n\r\n")?;
    String::from_utf8(head[..end].to_vec()).ok()
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        503 => "Service Unavailable",
        _ => "",
    }
}

fn respond_head(
    out: &mut impl Write,
    status: u16,
    content_type: &str,
    length: Option<usize>,
) -> io::Result<()> {
    let mut head = format!(
        "HTTP/1.1 {status} {}\r\nContent-Type: {content_type}\r\nCache-Control: no-cache\r\n\
         X-Content-Type-Options: nosniff\r\nConnection: close\r\n",
        reason(status)
    );
    if let Some(n) = length {
        head += &format!("Content-Length: {n}\r\n");
    }
    if status == 405 {
        head += "Allow: GET, HEAD\r\n";
    }
    head += "\r\n";
    out.write_all(head.as_bytes())
}

fn respond(
    out: &mut impl Write,
    status: u16,
    content_type: &str,
    body: &[u8],
    with_body: bool,
) -> io::Result<()> {
    respond_head(out, status, content_type, Some(body.len()))?;
    if with_body {
        out.write_all(body)?;
    }
    out.flush()
}

/// Writes one SSE message (`data: JSON`, blank line).
fn write_message(out: &mut impl Write, message: &Message) -> io::Result<()> {
    out.write_all(b"data: ")?;
    out.write_all(message.json.as_bytes())?;
    out.write_all(b"\n\n")
}

/// The event stream of one page: the kept messages, then new ones as they
/// come, a catch-up from the kept messages whenever the page fell behind,
/// until the hub closes or the page goes.
fn stream_events(stream: TcpStream, hub: &Hub, streams: &Streams) {
    let Some(sub) = hub.subscribe() else {
        let mut stream = stream;
        let why: &[u8] = if hub.is_closed() {
            b"the run has ended\n"
        } else {
            b"too many viewers\n"
        };
        let _ = respond(&mut stream, 503, "text/plain", why, true);
        return;
    };
    streams.add(&stream, &sub.behind);
    let mut out = BufWriter::new(stream);
    let mut run = || -> io::Result<()> {
        respond_head(&mut out, 200, "text/event-stream", None)?;
        write!(out, "retry: {RETRY_MS}\n\n")?;
        // The `seq` of the last message written.
        let mut last = 0;
        for m in &sub.snapshot {
            write_message(&mut out, m)?;
            last = last.max(m.seq);
        }
        out.flush()?;
        loop {
            if sub.behind.load(Ordering::SeqCst) {
                out.write_all(br#"data: {"type":"catch_up"}"#)?;
                out.write_all(b"\n\n")?;
                for m in hub.catch_up(&sub, last) {
                    write_message(&mut out, &m)?;
                    last = last.max(m.seq);
                }
                out.flush()?;
            }
            match sub.queue.recv_timeout(KEEPALIVE) {
                Ok(m) => {
                    write_message(&mut out, &m)?;
                    last = last.max(m.seq);
                }
                Err(crossbeam_channel::RecvTimeoutError::Timeout) => {
                    out.write_all(b": ping\n\n")?
                }
                Err(crossbeam_channel::RecvTimeoutError::Disconnected) => break,
            }
            // Written at once when nothing else is waiting.
            if sub.queue.is_empty() {
                out.flush()?;
            }
        }
        out.flush()
    };
    let _ = run();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_request_lines_and_hosts() {
        let r = parse_request("GET /events?x=1 HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nAccept: */*")
            .unwrap();
        assert_eq!(r.method, "GET");
        assert_eq!(r.path, "/events");
        assert_eq!(r.host.as_deref(), Some("127.0.0.1:8080"));
        assert!(parse_request("GET /\r\n").is_none());
        assert!(parse_request("hello").is_none());
        for ok in [
            "127.0.0.1:80",
            "localhost:8080",
            "[::1]:9",
            "LOCALHOST",
            "127.1.2.3",
        ] {
            assert!(is_loopback_host(ok), "{ok}");
        }
        for bad in ["evil.example:8080", "10.0.0.1:80", "[2001:db8::1]:80", ""] {
            assert!(!is_loopback_host(bad), "{bad}");
        }
    }
}
