//! The command line, thin over the library: `run`, `skeleton`, `render`,
//! `eval`, `synth`, `view`, `demo`. Exit codes: [`EXIT_CODES`].

use clap::{Args, Parser, Subcommand};
use skelstream::config::{Config, Mode};
use skelstream::input::{read_one_frame, FrameReader, ReadLimits};
use skelstream::output::files::SkeletonFormat;
use skelstream::stream::threads::{run, Housekeeping, Sink};
use skelstream::Error;
use std::path::PathBuf;

/// The exit codes, as `--help` lists them.
const EXIT_CODES: &str = "Exit codes:
  0  success (a closed stdout, as with `| head`, also ends quietly with 0)
  1  the run finished but some frames failed (each has an `error` event)
  2  usage error, or a failure that stopped the command (output not
     writable, unreadable ground truth)
  3  the run read no frame at all (empty directory or stdin, a folder
     without frame files)
  130, 143  interrupted by SIGINT or SIGTERM: the frames read were all
     finished (a second signal exits at once)";

/// No frame was read ([`EXIT_CODES`]).
const EXIT_NO_FRAME: i32 = 3;

/// Temporally coherent curve skeletons from streams of animated point clouds.
#[derive(Debug, Parser)]
#[command(name = "skelstream", version, about, long_about = None, after_help = EXIT_CODES)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Worker threads for the parallel inner loops (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Extract one skeleton per frame from files, directories or stdin (`-`);
    /// NDJSON events on stdout.
    #[command(after_help = EXIT_CODES)]
    Run(RunArgs),
    /// Draw a frame's points and skeleton (three orthographic views,
    /// junctions red, endpoints green) to PNG or SVG.
    Render(RenderArgs),
    /// One frame's complete skeleton (the key-frame extractor), written to a
    /// file (PLY with edges, OBJ or JSON by its extension) or as JSON on
    /// stdout (no `-o`, or `-o -`).
    Skeleton(SkeletonArgs),
    /// Score skeleton events against a ground-truth rig (gt.json): coverage,
    /// precision, recall at 3% (`--tau`), jitter, connected, topo_flips,
    /// id_drift, id_part_changes, id_kept, loops, extra_ends, length (with `--seen`: seen,
    /// recall_seen). One summary line on stdout.
    Eval(EvalArgs),
    /// Synthesize an animated articulated shape with its ground-truth rig:
    /// DIR/frames/frame_0000.ply ... and DIR/gt.json (`-` as DIR writes the
    /// frames to stdout as one concatenated PLY stream).
    Synth(SynthArgs),
    /// Print the whole configuration of a mode as JSON: every setting by the
    /// path that `--set PATH=VALUE` takes, with its default.
    Config(ConfigArgs),
    /// A finished run in the live view's page: its events and frames served
    /// at an address until Ctrl-C (`run --serve` shows a run as it goes).
    View(crate::live::ViewArgs),
    /// On built-in data: synthesize a short sequence in a temporary folder,
    /// run it, score it, and print the metrics and where the outputs are.
    Demo(DemoArgs),
}

#[derive(Debug, Args)]
struct SynthArgs {
    /// Which shape.
    #[arg(value_enum)]
    shape: skelstream::lab::synth::Shape,
    /// Output directory, or `-` for a PLY stream on stdout.
    dir: String,
    #[command(flatten)]
    options: skelstream::lab::synth::SynthOptions,
}

#[derive(Debug, Args)]
struct ConfigArgs {
    /// The mode whose preset to print.
    #[arg(long, value_enum, default_value_t = Config::default().mode)]
    mode: Mode,
    /// Settings to apply first, as `run --set` takes them.
    #[arg(long, value_name = "PATH=VALUE")]
    set: Vec<String>,
}

#[derive(Debug, Args)]
struct DemoArgs {
    /// Where to put the outputs (default: a new folder in the system's
    /// temporary directory).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Which shape.
    #[arg(long, value_enum, default_value = "walker")]
    shape: skelstream::lab::synth::Shape,
    /// Frames to synthesize.
    #[arg(long, default_value_t = 40)]
    frames: usize,
    /// Points per frame.
    #[arg(long, default_value_t = 20_000)]
    points: usize,
}

#[derive(Debug, Args)]
struct EvalArgs {
    /// Ground truth (gt.json).
    gt: PathBuf,
    /// NDJSON events of a run (`-` for stdin).
    events: String,
    /// Which stage's skeletons to score.
    #[arg(long, value_enum, default_value = "final")]
    stage: skelstream::output::event::Stage,
    /// Also write every metric and the per-frame values to this JSON file
    /// (`-`: the JSON on stdout, the summary line on stderr).
    #[arg(long)]
    json: Option<String>,
    /// Recall radius, fraction of the rig's diagonal (e.g. 0.06; the real
    /// characters' rigs are scored at 0.03 and 0.06).
    #[arg(long, default_value_t = skelstream::lab::eval::RECALL_RADIUS)]
    tau: f64,
    /// For a single-view scan: its frames and the clean frames of the same
    /// motion (folders or files, as `run` takes them); adds `seen` (the
    /// share of the rig the scan shows) and `recall_seen` (the recall over
    /// what it shows).
    #[arg(long, num_args = 2, value_names = ["SCAN_FRAMES", "CLEAN_FRAMES"])]
    seen: Vec<String>,
    /// Also print the recall of each chain of the rig (its bones between
    /// forks and leaves, named after the joint each ends in), a line each
    /// after the summary: which limb a skeleton misses.
    #[arg(long)]
    chains: bool,
}

#[derive(Debug, Args)]
struct SkeletonArgs {
    /// The frame file (the first frame of it).
    frame: String,
    /// Output file (.ply, .obj or .json); stdout (JSON) when absent or `-`.
    #[arg(short, long)]
    output: Option<String>,
    /// Extractor.
    #[arg(long, value_enum, default_value = "independent")]
    mode: Mode,
    /// Seed of every random choice.
    #[arg(long, default_value_t = Config::default().seed)]
    seed: u64,
}

#[derive(Debug, Args)]
struct RenderArgs {
    /// The frame file; with `--sequence`, the folder of a sequence's frame
    /// files (natural order: the n-th file is frame n).
    frame: String,
    /// Draw a contact sheet of a run: one row per frame (`--rows`), each
    /// with its skeleton from `--events` and its counts in the caption.
    #[arg(long, requires = "events")]
    sequence: bool,
    /// With --sequence: the frames to draw, e.g. `--rows 0,15,30,45`
    /// (default: the first key frame and three frames spread over the
    /// rest).
    #[arg(long, value_delimiter = ',')]
    rows: Vec<usize>,
    /// Output picture (.png or .svg; `-` writes a PNG to stdout).
    #[arg(short, long)]
    output: String,
    /// Take the skeleton from this NDJSON event file (`-` for stdin) instead
    /// of computing it.
    #[arg(long)]
    events: Option<String>,
    /// With --events: the frame index whose skeleton to draw.
    #[arg(long, default_value_t = 0)]
    index: usize,
    /// With --events: which stage's skeleton to draw.
    #[arg(long, value_enum, default_value = "final")]
    stage: skelstream::output::event::Stage,
    /// Extractor used when no --events is given.
    #[arg(long, value_enum, default_value = "independent")]
    mode: Mode,
    /// Seed of every random choice.
    #[arg(long, default_value_t = Config::default().seed)]
    seed: u64,
    /// Pixels per view (the picture is 3 views wide).
    #[arg(long, default_value_t = 500)]
    size: u32,
    /// Also draw the ground-truth bones of the frame from this `gt.json`
    /// (orange, under the skeleton).
    #[arg(long)]
    truth: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct RunArgs {
    /// Frame files (.ply .xyz .obj .off), directories of them (natural
    /// order), or `-` for a stream of concatenated PLY or blank-line
    /// separated XYZ frames on stdin.
    #[arg(required_unless_present = "watch")]
    inputs: Vec<String>,
    /// Follow this folder as a scanner fills it: frame files in natural
    /// order as they appear, each read once its size and time have not
    /// changed for 0.3 s (a file renamed into place too). Ends on Ctrl-C,
    /// on --watch-timeout, or when a file named END appears (after every
    /// frame before it).
    #[arg(long, value_name = "DIR", conflicts_with = "inputs")]
    watch: Option<PathBuf>,
    /// With --watch: end when no new frame file has come for this many
    /// seconds.
    #[arg(long, value_name = "SECS", requires = "watch")]
    watch_timeout: Option<f64>,
    /// Extractor: `propagate` (the paper's method: key skeletons propagated
    /// by registration onto spatio-temporal initial skeletons, forward
    /// live, revised backward when a segment closes), `initial`
    /// (spatio-temporal initial skeletons only; key frames complete),
    /// `independent` (the complete key-frame skeleton of every frame alone),
    /// `baseline` (per-frame L1-median contraction + minimum spanning tree
    /// + spur pruning, no temporal coherence).
    #[arg(long, value_enum, default_value_t = Config::default().mode)]
    mode: Mode,
    /// Skip the backward pass: final skeletons are the forward ones.
    #[arg(long)]
    forward_only: bool,
    /// Also write one skeleton file per frame into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Format of the files written with --out.
    #[arg(long, value_enum, default_value = "ply")]
    out_format: SkeletonFormat,
    /// Seed of every random choice.
    #[arg(long, default_value_t = Config::default().seed)]
    seed: u64,
    /// Temporal window radius r (frame s sees frames s-r..s+r).
    #[arg(long, default_value_t = Config::default().window.radius)]
    window: usize,
    /// A key frame every N frames (0: only --keys, user skeletons and the
    /// last frame).
    #[arg(long, default_value_t = Config::default().keys.every)]
    key_every: usize,
    /// Frames that are key frames, e.g. `--keys 0,45,90`.
    #[arg(long, value_delimiter = ',')]
    keys: Vec<usize>,
    /// A user-corrected key skeleton: `FRAME=FILE` (PLY with vertex and
    /// edge elements, OBJ with l lines, or JSON); repeatable.
    #[arg(long, value_name = "FRAME=FILE")]
    key_skeleton: Vec<String>,
    /// Also write the initial skeletons as `stage:"initial"` events.
    #[arg(long)]
    emit_initial: bool,
    /// Start each frame's spatio-temporal contraction cold instead of from
    /// the previous frame's samples.
    #[arg(long)]
    no_warm_start: bool,
    /// Print each stage's mean time per frame, the latency and the peak
    /// memory on stderr at the end.
    #[arg(long)]
    stats: bool,
    /// Largest vertex count a frame may declare (at most 200,000,000:
    /// the neighbour graphs index a frame's links with 32 bits).
    #[arg(long, default_value_t = Config::default().limits.max_points,
          value_parser = clap::value_parser!(u64).range(1..=200_000_000))]
    max_points: u64,
    /// Fewest valid points a frame needs.
    #[arg(long, default_value_t = Config::default().limits.min_points)]
    min_points: usize,
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
    /// Any setting of the configuration by its path, e.g. `--set
    /// keyframe.band=0.04` (repeatable; `skelstream config` lists them
    /// all with their defaults). Applied after the other options.
    #[arg(long, value_name = "PATH=VALUE")]
    set: Vec<String>,
    #[command(flatten)]
    serve: crate::live::ServeArgs,
}

/// Sets up logging on stderr: `RUST_LOG` if set, else `info` (or `warn`
/// when a progress bar is drawn).
fn init_logging() {
    use std::io::IsTerminal;
    let terminal = std::io::stderr().is_terminal();
    let default = if terminal { "warn" } else { "info" };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(terminal)
        .with_target(false)
        .try_init();
}

/// Parses the arguments, runs the command, and returns the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    init_logging();
    if let Some(n) = cli.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            eprintln!("skelstream: cannot set up {n} threads: {e}");
            return 2;
        }
    }
    let result = match cli.command {
        Command::Run(a) => cmd_run(a),
        Command::Render(a) => cmd_render(a),
        Command::Skeleton(a) => cmd_skeleton(a),
        Command::Eval(a) => cmd_eval(a),
        Command::Synth(a) => cmd_synth(a),
        Command::Config(a) => cmd_config(a),
        Command::View(a) => cmd_view(a),
        Command::Demo(a) => cmd_demo(a),
    };
    match result {
        Ok(code) => code,
        // The reader of stdout has gone (`| head`): it has what it wanted.
        Err(e) if e.is_broken_pipe() => 0,
        Err(e) => {
            eprintln!("skelstream: {e}");
            2
        }
    }
}

fn cmd_run(a: RunArgs) -> Result<i32, Error> {
    let mut config = Config {
        seed: a.seed,
        limits: ReadLimits {
            max_points: a.max_points,
            min_points: a.min_points,
        },
        emit_initial: a.emit_initial,
        forward_only: a.forward_only,
        ..Config::for_mode(a.mode)
    };
    config.window.radius = a.window;
    config.initial.warm_start = !a.no_warm_start;
    config.keys.every = a.key_every;
    config.keys.explicit = a.keys.clone();
    for spec in &a.key_skeleton {
        config.keys.user.push(load_key_skeleton(spec)?);
    }
    config.set_all(a.set.iter().map(String::as_str))?;
    let interrupt = Interrupt::install()?;
    let reader = match &a.watch {
        Some(dir) => {
            let params = skelstream::input::watch::WatchParams {
                timeout: a.watch_timeout.map(std::time::Duration::from_secs_f64),
                ..Default::default()
            };
            FrameReader::watch(dir, params, interrupt.stop.clone(), config.limits)
        }
        None => FrameReader::new(&a.inputs, config.limits),
    };
    let server = crate::live::start(&a.serve, Default::default(), false)?;
    let sink = Sink {
        live: server.as_ref().map(|s| s.hub()),
        events: Box::new(std::io::BufWriter::new(std::io::stdout())),
        files: a.out.map(|d| (d, a.out_format)),
        progress: !a.quiet,
        total: a
            .watch
            .is_none()
            .then(|| FrameReader::count_files(&a.inputs))
            .flatten(),
    };
    let report = run(reader, &config, sink, HOUSEKEEPING, interrupt.stop.clone())?;
    // Taken before lingering: a Ctrl-C that ends the lingering live view
    // does not make the finished run an interrupted one.
    let interrupted = interrupt.exit_code();
    if let Some(server) = server {
        crate::live::linger(server, Some(a.serve.serve_linger), &interrupt.stop);
    }
    tracing::info!(
        frames = report.frames,
        errors = report.errors,
        seconds = format!("{:.2}", report.seconds),
        "done"
    );
    if a.stats {
        eprint!("{}", skelstream::stream::stats::format_report(&report));
    }
    if let Some(code) = interrupted {
        eprintln!(
            "skelstream: interrupted: {} frames read, each with its final or error event",
            report.frames
        );
        return Ok(code);
    }
    if report.frames == 0 {
        let why = match &a.watch {
            Some(dir) => format!("no frame file came to {}", dir.display()),
            None => no_frame_hint(&a.inputs),
        };
        eprintln!("skelstream: no frame was read: {why}");
        return Ok(EXIT_NO_FRAME);
    }
    Ok(if report.errors > 0 { 1 } else { 0 })
}

/// Why `inputs` gave no frame, for a person: a folder without frame files
/// (naming the `frames` folder inside it, where there is one), or an empty
/// standard input.
fn no_frame_hint(inputs: &[String]) -> String {
    let mut why = Vec::new();
    for input in inputs {
        let p = std::path::Path::new(input);
        if input == "-" {
            why.push("standard input was empty".to_string());
        } else if p.is_dir() {
            let mut line = format!(
                "{input} holds no frame files (.{})",
                skelstream::input::FRAME_EXTENSIONS.join(" .")
            );
            let inner = p.join("frames");
            if inner.is_dir()
                && FrameReader::count_files(&[inner.display().to_string()]).unwrap_or(0) > 0
            {
                line += &format!("; did you mean {}?", inner.display());
            }
            why.push(line);
        }
    }
    if why.is_empty() {
        why.push(format!("{} named no frame", inputs.join(" ")));
    }
    why.join("; ")
}

/// Parses `FRAME=FILE` and reads the skeleton file.
fn load_key_skeleton(spec: &str) -> Result<(usize, skelstream::types::Skeleton), Error> {
    let what = format!("--key-skeleton {spec}");
    let (frame, file) = spec
        .split_once('=')
        .ok_or_else(|| Error::format(&what, "expected FRAME=FILE"))?;
    let frame: usize = frame
        .trim()
        .parse()
        .map_err(|_| Error::format(&what, format!("'{frame}' is not a frame index")))?;
    let s = skelstream::output::files::read_skeleton(std::path::Path::new(file))?;
    Ok((frame, s))
}

fn cmd_skeleton(a: SkeletonArgs) -> Result<i32, Error> {
    let config = Config {
        seed: a.seed,
        ..Config::for_mode(a.mode)
    };
    let frame = read_one_frame(&a.frame, config.limits)?;
    let s = extract(&frame, &config);
    let t = s.topology();
    eprintln!(
        "{} nodes, {} edges, {} endpoints, {} junctions, {} components, {} loops",
        s.len(),
        s.edges.len(),
        t.endpoints,
        t.junctions,
        t.components,
        t.loops
    );
    match a.output.as_deref() {
        Some(path) if path != "-" => {
            let path = std::path::Path::new(path);
            let format = SkeletonFormat::from_path(path)
                .ok_or_else(|| Error::format(path.display(), "use a .ply, .obj or .json file"))?;
            let file = std::fs::File::create(path).map_err(|e| Error::io(path.display(), e))?;
            let mut out = std::io::BufWriter::new(file);
            skelstream::output::files::write_skeleton(&mut out, &s, format)
                .and_then(|_| std::io::Write::flush(&mut out))
                .map_err(|e| Error::io(path.display(), e))?;
        }
        _ => {
            let mut out = std::io::stdout().lock();
            skelstream::output::files::write_skeleton(&mut out, &s, SkeletonFormat::Json)
                .map_err(|e| Error::io("stdout", e))?;
        }
    }
    Ok(0)
}

/// The skeleton of one frame by the extractor `mode`.
fn extract(frame: &skelstream::types::Frame, config: &Config) -> skelstream::types::Skeleton {
    skelstream::stream::stages::extract_one(frame, config)
}

/// SIGINT and SIGTERM for `run`: the first stops reading and lets the run
/// finish what it read (the stop flag of [`run`]); a second exits at once
/// with the signal's conventional code.
struct Interrupt {
    /// Set by the first signal.
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// The number of the signal that came.
    signal: std::sync::Arc<std::sync::atomic::AtomicUsize>,
}

impl Interrupt {
    fn install() -> Result<Self, Error> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let signal = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let failed = |e: std::io::Error| Error::io("installing the signal handlers", e);
        for sig in [SIGINT, SIGTERM] {
            // The exit on a second signal first: it looks at the flag before
            // the first signal's handler sets it.
            signal_hook::flag::register_conditional_shutdown(sig, exit_code_of(sig), stop.clone())
                .map_err(failed)?;
            signal_hook::flag::register(sig, stop.clone()).map_err(failed)?;
            signal_hook::flag::register_usize(sig, signal.clone(), sig as usize).map_err(failed)?;
        }
        Ok(Interrupt { stop, signal })
    }

    /// The exit code of an interrupted run (130 for SIGINT, 143 for
    /// SIGTERM), `None` when no signal came.
    fn exit_code(&self) -> Option<i32> {
        use std::sync::atomic::Ordering;
        self.stop
            .load(Ordering::SeqCst)
            .then(|| exit_code_of(self.signal.load(Ordering::SeqCst) as i32))
    }
}

/// 128 + the signal's number, the shells' convention.
fn exit_code_of(signal: i32) -> i32 {
    128 + signal
}

/// The binary owns its process: it lowers the key extractor's priority and
/// trims the heap after each segment (a library caller decides for
/// itself).
const HOUSEKEEPING: Housekeeping = Housekeeping {
    lower_key_priority: true,
    trim_heap: true,
};

fn cmd_render(a: RenderArgs) -> Result<i32, Error> {
    if a.sequence {
        return cmd_render_sequence(a);
    }
    let config = Config {
        seed: a.seed,
        ..Config::for_mode(a.mode)
    };
    let frame = read_one_frame(&a.frame, config.limits)?;
    let skeleton = match &a.events {
        Some(path) => load_events(path)?
            .iter()
            .filter_map(|e| match e {
                skelstream::Event::Skeleton(s) if s.frame == a.index && s.stage == a.stage => {
                    Some(s.skeleton())
                }
                _ => None,
            })
            .next_back()
            .ok_or_else(|| {
                Error::format(
                    path,
                    format!("no {:?} skeleton for frame {}", a.stage, a.index),
                )
            })?,
        None => extract(&frame, &config),
    };
    let truth = match &a.truth {
        Some(path) => {
            let gt = skelstream::lab::gt::GroundTruth::load(path)?;
            if a.index >= gt.frames.len() {
                return Err(Error::format(
                    path.display(),
                    format!("no frame {} (it has {})", a.index, gt.frames.len()),
                ));
            }
            gt.segments(a.index)
        }
        None => Vec::new(),
    };
    let to_stdout = a.output == "-";
    let path = if to_stdout {
        std::env::temp_dir().join(format!("skelstream-render-{}.png", std::process::id()))
    } else {
        PathBuf::from(&a.output)
    };
    let caption = match &a.events {
        Some(events) => format!(
            "frame {}  {:?}  {}",
            a.index,
            a.stage,
            std::path::Path::new(events)
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned())
        ),
        None => format!("{}  {:?}", a.frame, a.mode),
    };
    let row = skelstream::output::render::Row {
        points: &frame.points,
        truth: &truth,
        skeleton: Some(&skeleton),
        caption: &caption,
    };
    skelstream::output::render::render_sheet(&[row], &path, a.size)?;
    if to_stdout {
        let bytes = std::fs::read(&path).map_err(|e| Error::io(path.display(), e));
        let _ = std::fs::remove_file(&path);
        std::io::Write::write_all(&mut std::io::stdout().lock(), &bytes?)
            .map_err(|e| Error::io("stdout", e))?;
    } else {
        eprintln!("wrote {}", path.display());
    }
    Ok(0)
}

/// `render --sequence`: a contact sheet of a run's skeletons of stage
/// `a.stage`, one row per frame, over the frames and, with `--truth`, the
/// rig.
fn cmd_render_sequence(a: RenderArgs) -> Result<i32, Error> {
    let events_path = a.events.as_deref().unwrap_or("-");
    let events = load_events(events_path)?;
    let files = skelstream::input::list_frame_files(std::path::Path::new(&a.frame))
        .map_err(|e| Error::io(&a.frame, e))?;
    let mut shown: std::collections::BTreeMap<usize, (bool, skelstream::Skeleton)> =
        Default::default();
    for e in &events {
        if let skelstream::Event::Skeleton(s) = e {
            if s.stage == a.stage {
                shown.insert(s.frame, (s.key, s.skeleton()));
            }
        }
    }
    if shown.is_empty() {
        return Err(Error::format(
            events_path,
            format!("no {:?} skeletons", a.stage),
        ));
    }
    let rows = if a.rows.is_empty() {
        sheet_rows(&shown)
    } else {
        a.rows.clone()
    };
    let gt = match &a.truth {
        Some(path) => Some(skelstream::lab::gt::GroundTruth::load(path)?),
        None => None,
    };
    let mut frames = Vec::new();
    for &t in &rows {
        let file = files.get(t).ok_or_else(|| {
            Error::format(&a.frame, format!("no frame {t} (it has {})", files.len()))
        })?;
        let frame = read_one_frame(&file.display().to_string(), Default::default())?;
        let (key, skeleton) = shown.get(&t).cloned().ok_or_else(|| {
            Error::format(
                events_path,
                format!("no {:?} skeleton for frame {t}", a.stage),
            )
        })?;
        let truth = gt
            .as_ref()
            .filter(|g| t < g.frames.len())
            .map_or(Vec::new(), |g| g.segments(t));
        let topo = skeleton.topology();
        let stage = format!("{:?}", a.stage).to_lowercase();
        let key_mark = if key { " key" } else { "" };
        let caption = match gt.as_ref().filter(|g| t < g.frames.len()) {
            Some(g) => {
                let rig: f64 = truth.iter().map(|[p, q]| (p - q).norm()).sum();
                format!(
                    "frame {t} {stage}{key_mark}  ends {} (rig {})  junctions {}  loops {}  length {:.2}x",
                    topo.endpoints,
                    g.leaf_count(t),
                    topo.junctions,
                    topo.loops,
                    skeleton.length() / rig.max(1e-12)
                )
            }
            None => format!(
                "frame {t} {stage}{key_mark}  ends {}  junctions {}  loops {}",
                topo.endpoints, topo.junctions, topo.loops
            ),
        };
        frames.push((frame, truth, skeleton, caption));
    }
    let sheet: Vec<skelstream::output::render::Row> = frames
        .iter()
        .map(|(f, truth, s, caption)| skelstream::output::render::Row {
            points: &f.points,
            truth,
            skeleton: Some(s),
            caption,
        })
        .collect();
    let path = PathBuf::from(&a.output);
    skelstream::output::render::render_sheet(&sheet, &path, a.size)?;
    eprintln!("wrote {} ({} rows)", path.display(), sheet.len());
    Ok(0)
}

/// The default rows of a contact sheet: the first key frame, then three
/// frames spread evenly over the rest of the run.
fn sheet_rows(
    shown: &std::collections::BTreeMap<usize, (bool, skelstream::Skeleton)>,
) -> Vec<usize> {
    let frames: Vec<usize> = shown.keys().copied().collect();
    let key = shown
        .iter()
        .find(|(_, (k, _))| *k)
        .map_or(frames[0], |(t, _)| *t);
    let rest: Vec<usize> = frames.iter().copied().filter(|&t| t != key).collect();
    let mut rows = vec![key];
    for q in 1..=3 {
        if let Some(&t) = rest.get(rest.len() * q / 4) {
            if !rows.contains(&t) {
                rows.push(t);
            }
        }
    }
    rows
}

/// Reads an NDJSON event file (`-` for stdin).
fn load_events(path: &str) -> Result<Vec<skelstream::Event>, Error> {
    if path == "-" {
        skelstream::output::event::read_events(std::io::stdin().lock(), "stdin")
    } else {
        let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        skelstream::output::event::read_events(std::io::BufReader::new(f), path)
    }
}

fn cmd_view(a: crate::live::ViewArgs) -> Result<i32, Error> {
    let events = load_events(a.events())?;
    let interrupt = Interrupt::install()?;
    crate::live::cmd_view(a, events, &interrupt.stop, Config::default().limits)
}

/// Every frame's points of `input` (a folder, files or `-`, as `run`
/// reads them); a frame that cannot be read is an error naming it.
fn read_points(input: &str) -> Result<Vec<Vec<skelstream::Point>>, Error> {
    let limits = Config::default().limits;
    FrameReader::new(&[input.to_string()], limits)
        .map(|item| {
            item.map(|f| f.points)
                .map_err(|e| Error::format(format!("{} (frame {})", e.source, e.index), e.message))
        })
        .collect()
}

fn cmd_eval(a: EvalArgs) -> Result<i32, Error> {
    let gt = skelstream::GroundTruth::load(&a.gt)?;
    let events = load_events(&a.events)?;
    let seen = match a.seen.as_slice() {
        [scan, clean] => Some(skelstream::lab::eval::SeenBy {
            scan: read_points(scan)?,
            clean: read_points(clean)?,
        }),
        _ => None,
    };
    let options = skelstream::lab::eval::EvalOptions { tau: a.tau, seen };
    let report = skelstream::lab::eval::evaluate_with(&gt, &events, a.stage, &options);
    let text = || serde_json::to_string_pretty(&report).map_err(|e| Error::format("report", e));
    let mut summary = vec![report.summary_line()];
    if a.chains {
        summary.extend(report.chain_lines());
    }
    match a.json.as_deref() {
        Some("-") => {
            summary.iter().for_each(|l| eprintln!("{l}"));
            println!("{}", text()?);
        }
        Some(path) => {
            summary.iter().for_each(|l| println!("{l}"));
            std::fs::write(path, text()?).map_err(|e| Error::io(path, e))?;
        }
        None => summary.iter().for_each(|l| println!("{l}")),
    }
    Ok(0)
}

fn cmd_synth(a: SynthArgs) -> Result<i32, Error> {
    if a.dir == "-" {
        let mut out = std::io::BufWriter::new(std::io::stdout().lock());
        skelstream::lab::synth::write_stream(a.shape, &a.options, &mut out)
            .map_err(|e| Error::io("stdout", e))?;
        return Ok(0);
    }
    let dir = PathBuf::from(&a.dir);
    let gt = skelstream::lab::synth::write_sequence(a.shape, &a.options, &dir)
        .map_err(|e| Error::io(dir.display(), e))?;
    eprintln!(
        "wrote {} frames of {} ({} joints) to {}",
        gt.frames.len(),
        a.shape.name(),
        gt.joints.len(),
        dir.display()
    );
    Ok(0)
}

fn cmd_config(a: ConfigArgs) -> Result<i32, Error> {
    let mut config = Config::for_mode(a.mode);
    config.set_all(a.set.iter().map(String::as_str))?;
    println!("{}", config.to_json());
    Ok(0)
}

fn cmd_demo(a: DemoArgs) -> Result<i32, Error> {
    let dir = a.dir.unwrap_or_else(|| {
        std::env::temp_dir().join(format!("skelstream-demo-{}", std::process::id()))
    });
    let options = skelstream::lab::synth::SynthOptions {
        frames: a.frames,
        points: a.points,
        ..Default::default()
    };
    eprintln!(
        "synthesizing {} frames of '{}' in {}",
        a.frames,
        a.shape.name(),
        dir.display()
    );
    let gt = skelstream::lab::synth::write_sequence(a.shape, &options, &dir)
        .map_err(|e| Error::io(dir.display(), e))?;
    let frames_dir = dir.join("frames");
    let events_path = dir.join("events.ndjson");
    let config = Config::default();
    let events =
        std::fs::File::create(&events_path).map_err(|e| Error::io(events_path.display(), e))?;
    let inputs = [frames_dir.display().to_string()];
    let sink = Sink {
        events: Box::new(std::io::BufWriter::new(events)),
        files: Some((dir.join("skeletons"), SkeletonFormat::Ply)),
        progress: true,
        total: FrameReader::count_files(&inputs),
        live: None,
    };
    let reader = FrameReader::new(&inputs, config.limits);
    let report = run(reader, &config, sink, HOUSEKEEPING, Default::default())?;
    let events = load_events(&events_path.display().to_string())?;
    let score = skelstream::lab::eval::evaluate(&gt, &events, skelstream::Stage::Final);
    let picture = dir.join("frame_0000.png");
    let first = read_one_frame(&frames_dir.display().to_string(), config.limits)?;
    let skeleton = events.iter().find_map(|e| match e {
        skelstream::Event::Skeleton(s) if s.frame == 0 && s.stage == skelstream::Stage::Final => {
            Some(s.skeleton())
        }
        _ => None,
    });
    skelstream::output::render::render(&first.points, &[], skeleton.as_ref(), &picture, 500)?;
    println!(
        "ran {} frames ({} errors) in {:.1} s: {:.1} frames/s",
        report.frames,
        report.errors,
        report.seconds,
        report.frames as f64 / report.seconds.max(1e-9)
    );
    println!("{}", score.summary_line());
    println!("frames:    {}", frames_dir.display());
    println!("truth:     {}", dir.join("gt.json").display());
    println!("events:    {}", events_path.display());
    println!("skeletons: {}", dir.join("skeletons").display());
    println!("picture:   {}", picture.display());
    Ok(if report.errors > 0 { 1 } else { 0 })
}
