//! The command line: `run`, `synth`, `eval`, `demo`.
//!
//! Exit codes: 0 success; 1 the run finished but some frames failed (each
//! has an `error` event); 2 usage error or a failure that stopped the
//! command (unreadable ground truth, output that cannot be written).

use clap::{Args, Parser, Subcommand};
use skelstream::config::{Config, Mode};
use skelstream::input::{read_one_frame, FrameReader, ReadLimits};
use skelstream::output::files::SkeletonFormat;
use skelstream::stream::threads::{run, Sink};
use std::path::PathBuf;

/// Temporally coherent curve skeletons from streams of animated point clouds.
#[derive(Debug, Parser)]
#[command(name = "skelstream", version, about, long_about = None)]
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
    Run(RunArgs),
    /// Draw a frame's points and skeleton (three orthographic views,
    /// junctions red, endpoints green) to PNG or SVG.
    Render(RenderArgs),
    /// One frame's complete L1-medial skeleton, written to a file (PLY with
    /// edges, OBJ or JSON by its extension) or as JSON on stdout.
    Skeleton(SkeletonArgs),
    /// Score skeleton events against a ground-truth rig (gt.json): coverage,
    /// precision, recall at 3%, jitter, connected, topo_flips, id_drift,
    /// id_kept. One summary line on stdout.
    Eval(EvalArgs),
    /// Synthesize an animated articulated shape with its ground-truth rig:
    /// DIR/frames/frame_0000.ply ... and DIR/gt.json (`-` as DIR writes the
    /// frames to stdout as one concatenated PLY stream).
    Synth(SynthArgs),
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
    /// Also write every metric and the per-frame values to this JSON file.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct SkeletonArgs {
    /// The frame file (the first frame of it).
    frame: String,
    /// Output file (.ply, .obj or .json); stdout (JSON) when absent.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Extractor.
    #[arg(long, value_enum, default_value = "independent")]
    mode: Mode,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Debug, Args)]
struct RenderArgs {
    /// The frame file.
    frame: String,
    /// Output picture (.png or .svg).
    #[arg(short, long)]
    output: PathBuf,
    /// Take the skeleton from this NDJSON event file instead of computing it.
    #[arg(long)]
    events: Option<PathBuf>,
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
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Pixels per view (the picture is 3 views wide).
    #[arg(long, default_value_t = 500)]
    size: u32,
    /// Also draw the ground-truth bones of frame `--index` from this
    /// `gt.json` (orange, under the skeleton).
    #[arg(long)]
    truth: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct RunArgs {
    /// Frame files (.ply .xyz .obj .off), directories of them (natural
    /// order), or `-` for a stream of concatenated PLY or blank-line
    /// separated XYZ frames on stdin.
    #[arg(required = true)]
    inputs: Vec<String>,
    /// Extractor: `propagate` (the paper's method: key skeletons propagated
    /// by registration onto spatio-temporal initial skeletons, forward
    /// live, revised backward when a segment closes), `initial`
    /// (spatio-temporal initial skeletons only; key frames complete),
    /// `independent` (complete L1-medial skeleton of every frame alone),
    /// `baseline` (per-frame L1-median contraction + minimum spanning tree
    /// + spur pruning, no temporal coherence).
    #[arg(long, value_enum, default_value = "propagate")]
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
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Temporal window radius r (frame s sees frames s-r..s+r).
    #[arg(long, default_value_t = 2)]
    window: usize,
    /// A key frame every N frames (0: only --keys, user skeletons and the
    /// last frame).
    #[arg(long, default_value_t = 30)]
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
    #[arg(long, default_value_t = ReadLimits::default().max_points,
          value_parser = clap::value_parser!(u64).range(1..=200_000_000))]
    max_points: u64,
    /// Fewest valid points a frame needs.
    #[arg(long, default_value_t = ReadLimits::default().min_points)]
    min_points: usize,
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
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
        Command::Demo(a) => cmd_demo(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("skelstream: {e}");
            2
        }
    }
}

fn cmd_run(a: RunArgs) -> Result<i32, String> {
    let mut config = Config {
        seed: a.seed,
        mode: a.mode,
        limits: ReadLimits {
            max_points: a.max_points,
            min_points: a.min_points,
        },
        emit_initial: a.emit_initial,
        ..Config::default()
    };
    config.window.radius = a.window;
    config.initial.warm_start = !a.no_warm_start;
    config.forward_only = a.forward_only;
    config.keys.every = a.key_every;
    config.keys.explicit = a.keys.clone();
    for spec in &a.key_skeleton {
        config.keys.user.push(load_key_skeleton(spec)?);
    }
    let reader = FrameReader::new(&a.inputs, config.limits);
    let sink = Sink {
        events: Box::new(std::io::BufWriter::new(std::io::stdout())),
        files: a.out.map(|d| (d, a.out_format)),
        progress: !a.quiet,
    };
    let report = run(reader, &config, sink)?;
    tracing::info!(
        frames = report.frames,
        errors = report.errors,
        seconds = format!("{:.2}", report.seconds),
        "done"
    );
    if a.stats {
        eprint!("{}", skelstream::stream::stats::format_report(&report));
    }
    Ok(if report.errors > 0 { 1 } else { 0 })
}

/// Parses `FRAME=FILE` and reads the skeleton file.
fn load_key_skeleton(spec: &str) -> Result<(usize, skelstream::types::Skeleton), String> {
    let (frame, file) = spec
        .split_once('=')
        .ok_or_else(|| format!("--key-skeleton {spec}: expected FRAME=FILE"))?;
    let frame: usize = frame
        .trim()
        .parse()
        .map_err(|_| format!("--key-skeleton {spec}: '{frame}' is not a frame index"))?;
    let s = skelstream::output::files::read_skeleton(std::path::Path::new(file))
        .map_err(|e| format!("--key-skeleton {file}: {e}"))?;
    Ok((frame, s))
}

fn cmd_skeleton(a: SkeletonArgs) -> Result<i32, String> {
    let config = Config {
        seed: a.seed,
        mode: a.mode,
        ..Config::default()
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
    match &a.output {
        Some(path) => {
            let format = SkeletonFormat::from_path(path)
                .ok_or_else(|| format!("{}: use a .ply, .obj or .json file", path.display()))?;
            let mut out = std::io::BufWriter::new(
                std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?,
            );
            skelstream::output::files::write_skeleton(&mut out, &s, format)
                .and_then(|_| std::io::Write::flush(&mut out))
                .map_err(|e| format!("{}: {e}", path.display()))?;
        }
        None => {
            let mut out = std::io::stdout().lock();
            skelstream::output::files::write_skeleton(&mut out, &s, SkeletonFormat::Json)
                .map_err(|e| format!("stdout: {e}"))?;
        }
    }
    Ok(0)
}

/// The skeleton of one frame by the extractor `mode`.
fn extract(frame: &skelstream::types::Frame, config: &Config) -> skelstream::types::Skeleton {
    skelstream::stream::threads::extract_one(frame, config)
}

fn cmd_render(a: RenderArgs) -> Result<i32, String> {
    let config = Config {
        seed: a.seed,
        mode: a.mode,
        ..Config::default()
    };
    let frame = read_one_frame(&a.frame, config.limits)?;
    let skeleton = match &a.events {
        Some(path) => {
            let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
            let events = skelstream::output::event::read_events(std::io::BufReader::new(file))
                .map_err(|e| format!("{}: {e}", path.display()))?;
            events
                .iter()
                .filter_map(|e| match e {
                    skelstream::Event::Skeleton(s) if s.frame == a.index && s.stage == a.stage => {
                        Some(s.skeleton())
                    }
                    _ => None,
                })
                .next_back()
                .ok_or_else(|| {
                    format!(
                        "{}: no {:?} skeleton for frame {}",
                        path.display(),
                        a.stage,
                        a.index
                    )
                })?
        }
        None => extract(&frame, &config),
    };
    let truth = match &a.truth {
        Some(path) => {
            let gt = skelstream::lab::gt::GroundTruth::load(path).map_err(|e| e.to_string())?;
            if a.index >= gt.frames.len() {
                return Err(format!(
                    "{}: no frame {} (it has {})",
                    path.display(),
                    a.index,
                    gt.frames.len()
                ));
            }
            gt.segments(a.index)
        }
        None => Vec::new(),
    };
    skelstream::output::render::render(&frame.points, &truth, Some(&skeleton), &a.output, a.size)?;
    eprintln!("wrote {}", a.output.display());
    Ok(0)
}

/// Reads an NDJSON event file (`-` for stdin).
fn load_events(path: &str) -> Result<Vec<skelstream::Event>, String> {
    let parse = |r: Box<dyn std::io::BufRead>| {
        skelstream::output::event::read_events(r).map_err(|e| format!("{path}: {e}"))
    };
    if path == "-" {
        parse(Box::new(std::io::stdin().lock()))
    } else {
        let f = std::fs::File::open(path).map_err(|e| format!("{path}: {e}"))?;
        parse(Box::new(std::io::BufReader::new(f)))
    }
}

fn cmd_eval(a: EvalArgs) -> Result<i32, String> {
    let gt = skelstream::GroundTruth::load(&a.gt).map_err(|e| e.to_string())?;
    let events = load_events(&a.events)?;
    let report = skelstream::lab::eval::evaluate(&gt, &events, a.stage);
    println!("{}", report.summary_line());
    if let Some(path) = &a.json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(0)
}

fn cmd_synth(a: SynthArgs) -> Result<i32, String> {
    if a.dir == "-" {
        let mut out = std::io::BufWriter::new(std::io::stdout().lock());
        skelstream::lab::synth::write_stream(a.shape, &a.options, &mut out)
            .map_err(|e| format!("stdout: {e}"))?;
        return Ok(0);
    }
    let dir = PathBuf::from(&a.dir);
    let gt = skelstream::lab::synth::write_sequence(a.shape, &a.options, &dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    eprintln!(
        "wrote {} frames of {} ({} joints) to {}",
        gt.frames.len(),
        a.shape.name(),
        gt.joints.len(),
        dir.display()
    );
    Ok(0)
}

fn cmd_demo(a: DemoArgs) -> Result<i32, String> {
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
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    let frames_dir = dir.join("frames");
    let events_path = dir.join("events.ndjson");
    let config = Config::default();
    let events = std::fs::File::create(&events_path)
        .map_err(|e| format!("{}: {e}", events_path.display()))?;
    let sink = Sink {
        events: Box::new(std::io::BufWriter::new(events)),
        files: Some((dir.join("skeletons"), SkeletonFormat::Ply)),
        progress: true,
    };
    let reader = FrameReader::new(&[frames_dir.display().to_string()], config.limits);
    let report = run(reader, &config, sink)?;
    let events = load_events(&events_path.display().to_string())?;
    let score = skelstream::lab::eval::evaluate(&gt, &events, skelstream::Stage::Final);
    let picture = dir.join("frame_0000.png");
    let first = read_one_frame(
        &frames_dir.join("frame_0000.ply").display().to_string(),
        config.limits,
    )?;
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
