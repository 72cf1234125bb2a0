//! The live view on the command line: `run --serve ADDR` and `view`.

use clap::Args;
use skelstream::input::{FrameReader, ReadLimits};
use skelstream::output::event::{ErrorEvent, Event};
use skelstream::output::live::hub::{HubLimits, KEEP_FRAMES};

/// Most frames `view` keeps (and its page): a finished run is kept whole up
/// to this many, about 100 MB.
const VIEW_MAX_FRAMES: usize = 1000;
use skelstream::output::live::{LiveServer, ServeOptions};
use skelstream::Error;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often a lingering server looks at the interrupt flag.
const LINGER_POLL: Duration = Duration::from_millis(100);

/// Where to serve the live view.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Show the run in a browser: serve a live view at this address (e.g.
    /// 127.0.0.1:8080; port 0 takes a free one). Its URL is printed on
    /// stderr; stdout is unchanged.
    #[arg(long, value_name = "ADDR")]
    pub serve: Option<SocketAddr>,
    /// Allow --serve on an address other than loopback: the page shows the
    /// capture to whoever can reach it.
    #[arg(long, requires = "serve")]
    pub serve_remote: bool,
    /// With --serve: keep serving for this many seconds after the run (a
    /// page already open keeps what it received anyway).
    #[arg(long, value_name = "SECS", requires = "serve", default_value_t = 0.0)]
    pub serve_linger: f64,
}

/// Starts the live view asked for, if any (of a finished run when
/// `replay`), and says where it is.
pub fn start(
    args: &ServeArgs,
    limits: HubLimits,
    replay: bool,
) -> Result<Option<LiveServer>, Error> {
    let Some(addr) = args.serve else {
        return Ok(None);
    };
    let server = LiveServer::start(ServeOptions {
        addr,
        allow_remote: args.serve_remote,
        limits,
        replay,
    })?;
    eprintln!("skelstream: live view at http://{}/", server.addr());
    Ok(Some(server))
}

/// Serves on until `seconds` have passed (`None`: until an interrupt) or
/// an interrupt comes, then stops the server.
pub fn linger(server: LiveServer, seconds: Option<f64>, stop: &AtomicBool) {
    let start = Instant::now();
    let done = |t: Instant| seconds.is_some_and(|s| t.elapsed().as_secs_f64() >= s);
    while !stop.load(Ordering::SeqCst) && !done(start) {
        std::thread::sleep(LINGER_POLL);
    }
    let stats = server.hub().stats();
    server.shutdown();
    eprintln!(
        "skelstream: live view: {} pages served; {} messages dropped for pages that fell \
         behind, {} catch-ups",
        stats.pages, stats.dropped, stats.catch_ups
    );
}

/// `skelstream view`: a finished run in the live view's page.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The run's NDJSON events (`-` for stdin).
    events: String,
    /// The run's frames: files or folders, as `run` took them (the n-th
    /// frame read is frame n).
    #[arg(long, required = true, num_args = 1..)]
    frames: Vec<String>,
    /// The address to serve at (port 0 takes a free one).
    #[arg(long, default_value = skelstream::output::live::DEFAULT_ADDR)]
    serve: SocketAddr,
    /// Allow an address other than loopback.
    #[arg(long)]
    serve_remote: bool,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long, value_name = "SECS")]
    serve_for: Option<f64>,
}

impl ViewArgs {
    /// The events' path.
    pub fn events(&self) -> &str {
        &self.events
    }
}

/// Publishes a finished run and serves it until Ctrl-C or `--serve-for`.
pub fn cmd_view(
    a: ViewArgs,
    events: Vec<Event>,
    stop: &AtomicBool,
    read_limits: ReadLimits,
) -> Result<i32, Error> {
    let count = FrameReader::count_files(&a.frames).unwrap_or(0) as usize;
    let limits = HubLimits {
        keep_frames: count.clamp(KEEP_FRAMES, VIEW_MAX_FRAMES),
        ..HubLimits::default()
    };
    let args = ServeArgs {
        serve: Some(a.serve),
        serve_remote: a.serve_remote,
        serve_linger: 0.0,
    };
    let server = start(&args, limits, true)?.expect("an address was given");
    let hub = server.hub();
    let mut read = 0usize;
    for item in FrameReader::new(&a.frames, read_limits) {
        match item {
            Ok(frame) => hub.publish_points(frame.index, &frame.points),
            Err(e) => hub.publish_event(&Event::Error(ErrorEvent {
                frame: e.index,
                source: e.source.clone(),
                message: e.message.clone(),
            })),
        }
        read += 1;
    }
    for e in &events {
        hub.publish_event(e);
    }
    eprintln!(
        "skelstream: {read} frames and {} events served; Ctrl-C ends it",
        events.len()
    );
    linger(server, a.serve_for, stop);
    Ok(0)
}
