//! The live view: a local web page that draws a run's points and skeletons
//! as the frames stream in (`skelstream run … --serve ADDR`), or a finished
//! run's (`skelstream view`).
//!
//! ```text
//! run ─events, points─▶ Hub ──bounded queue──▶ page thread ─SSE─▶ browser
//!                        │   └─bounded queue──▶ page thread ─SSE─▶ browser
//!                        └─ the last frames' messages, for late pages and catch-ups
//! ```
//!
//! A [`LiveServer`] listens on one address (loopback unless
//! [`ServeOptions::allow_remote`]) and serves a fixed table of files
//! ([`page::ASSETS`]: the page, its script, three.js) and the event stream
//! at [`page::EVENTS`]: Server-Sent Events whose every `data:` is one JSON
//! object — the run's `skeleton`, `error` and `summary` events as on
//! stdout, a `points` message per frame (a subsample of its points, sent
//! when it arrives), and `catch_up` before the kept frames are sent again
//! to a page that fell behind.
//!
//! Publishing never waits on a page: [`hub::Hub`] gives each page a bounded
//! queue and drops what a slow or stalled page cannot take; that page
//! catches up from the frames the hub keeps once it can take more, and a
//! page whose socket stays blocked for [`http::WRITE_TIMEOUT`] is
//! disconnected (the browser reconnects and starts from the kept frames).
//!
//! ```no_run
//! use skelstream::output::live::{LiveServer, ServeOptions};
//! let server = LiveServer::start(ServeOptions::default())?;
//! eprintln!("live view at http://{}/", server.addr());
//! server.hub().publish_points(0, &[skelstream::Point::origin()]);
//! server.shutdown();
//! # Ok::<(), skelstream::Error>(())
//! ```

pub mod http;
pub mod hub;
pub mod page;

use crate::error::{Error, Result};
use hub::{Hub, HubLimits};
use std::net::{SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The address the live view takes by default.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8080";
/// How often the accepting thread looks at its stop flag.
const ACCEPT_POLL: Duration = Duration::from_millis(20);
/// How long [`LiveServer::shutdown`] waits for the pages' threads to send
/// what their queues hold; pages that fell behind are not waited for.
pub const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);
/// How often a shutdown looks at the pages' threads.
const SHUTDOWN_POLL: Duration = Duration::from_millis(10);
/// Connections served at once (pages, their scripts, stray requests); more
/// are answered 503.
const MAX_CONNECTIONS: usize = 64;

/// Where and how to serve.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// The address to listen on (port 0: any free port, see
    /// [`LiveServer::addr`]).
    pub addr: SocketAddr,
    /// Whether an address other than loopback may be taken: the page
    /// shows a capture to whoever can reach the address.
    pub allow_remote: bool,
    /// What the hub keeps and queues.
    pub limits: HubLimits,
    /// Whether it shows a finished run ([`Hub::new_replay`]).
    pub replay: bool,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            addr: DEFAULT_ADDR.parse().expect("a socket address"),
            allow_remote: false,
            limits: HubLimits::default(),
            replay: false,
        }
    }
}

/// A running live view: a listening socket and its threads.
pub struct LiveServer {
    hub: Arc<Hub>,
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    connections: Arc<AtomicUsize>,
    streams: Arc<http::Streams>,
    accept: Option<std::thread::JoinHandle<()>>,
}

impl LiveServer {
    /// Binds the address and starts serving. Fails on an address other
    /// than loopback without [`ServeOptions::allow_remote`], or one that
    /// cannot be bound.
    pub fn start(options: ServeOptions) -> Result<Self> {
        let what = format!("--serve {}", options.addr);
        if !options.addr.ip().is_loopback() && !options.allow_remote {
            return Err(Error::format(
                &what,
                "not a loopback address: the live view shows the capture to whoever \
                 reaches it; add --serve-remote to allow that",
            ));
        }
        let listener = TcpListener::bind(options.addr).map_err(|e| Error::io(&what, e))?;
        let addr = listener.local_addr().map_err(|e| Error::io(&what, e))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| Error::io(&what, e))?;
        let hub = Arc::new(if options.replay {
            Hub::new_replay(options.limits)
        } else {
            Hub::new(options.limits)
        });
        let stop = Arc::new(AtomicBool::new(false));
        let connections = Arc::new(AtomicUsize::new(0));
        let streams = Arc::new(http::Streams::default());
        let (h, s, c, st) = (
            hub.clone(),
            stop.clone(),
            connections.clone(),
            streams.clone(),
        );
        let accept = std::thread::Builder::new()
            .name("live view".into())
            .spawn(move || accept_loop(listener, addr, &h, &st, &s, &c))
            .map_err(|e| Error::Thread(format!("cannot start the live view: {e}")))?;
        Ok(LiveServer {
            hub,
            addr,
            stop,
            connections,
            streams,
            accept: Some(accept),
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The hub to publish to.
    pub fn hub(&self) -> Arc<Hub> {
        self.hub.clone()
    }

    /// Stops accepting, lets every page that keeps up receive what its
    /// queue holds (for at most [`SHUTDOWN_GRACE`]), and ends every stream.
    pub fn shutdown(mut self) {
        self.stop_now();
    }

    fn stop_now(&mut self) {
        self.hub.close();
        self.stop.store(true, Ordering::SeqCst);
        if let Some(a) = self.accept.take() {
            let _ = a.join();
        }
        let start = Instant::now();
        while start.elapsed() < SHUTDOWN_GRACE {
            let connections = self.connections.load(Ordering::SeqCst);
            let (streams, behind) = self.streams.open_and_behind();
            // Done when only pages that fell behind are left: they would
            // need a catch-up to end well, and a stalled one never takes it.
            if connections == 0 || (connections == streams && behind == streams) {
                break;
            }
            std::thread::sleep(SHUTDOWN_POLL);
        }
        self.streams.shut_down();
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if self.accept.is_some() {
            self.stop_now();
        }
    }
}

/// Accepts connections until `stop`, one thread each.
fn accept_loop(
    listener: TcpListener,
    addr: SocketAddr,
    hub: &Arc<Hub>,
    streams: &Arc<http::Streams>,
    stop: &AtomicBool,
    connections: &Arc<AtomicUsize>,
) {
    while !stop.load(Ordering::SeqCst) {
        let stream = match listener.accept() {
            Ok((s, _)) => s,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(ACCEPT_POLL);
                continue;
            }
            Err(e) => {
                tracing::warn!("live view: {e}");
                std::thread::sleep(ACCEPT_POLL);
                continue;
            }
        };
        let _ = stream.set_nonblocking(false);
        if connections.load(Ordering::SeqCst) >= MAX_CONNECTIONS {
            http::refuse(stream);
            continue;
        }
        let counted = Counted::new(connections.clone());
        let (h, st) = (hub.clone(), streams.clone());
        let _ = std::thread::Builder::new()
            .name("live page".into())
            .spawn(move || {
                let _counted = counted;
                http::serve_connection(stream, &h, &st, addr);
            });
    }
}

/// One open connection in a count, taken back when dropped (also when its
/// thread panics or cannot start).
struct Counted(Arc<AtomicUsize>);

impl Counted {
    fn new(count: Arc<AtomicUsize>) -> Self {
        count.fetch_add(1, Ordering::SeqCst);
        Counted(count)
    }
}

impl Drop for Counted {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}
