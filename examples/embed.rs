//! Using skelstream as a library: frames in, skeletons out, in your own
//! program.
//!
//! `cargo run --release --example embed` skeletonises a short synthetic
//! walk built in memory; `cargo run --release --example embed -- DIR`
//! reads the frame files of `DIR` instead (PLY, XYZ, OBJ, OFF).
//!
//! A live consumer shows each frame's `forward` skeleton as it comes and
//! replaces it by the `final` one when the frame's segment closes; node ids
//! follow the body from frame to frame.

use skelstream::input::{FrameReader, ReadLimits};
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::{Config, Event, Frame, Skeletonizer, Stage};

fn main() -> Result<(), skelstream::Error> {
    let mut config = Config::default();
    // Any setting by its path, as `skelstream run --set` takes it.
    config.set("keys.every", "15")?;
    let mut skel = Skeletonizer::new(config);

    let mut events = Vec::new();
    match std::env::args().nth(1) {
        Some(dir) => {
            for item in FrameReader::new(&[dir], ReadLimits::default()) {
                events.extend(skel.push_read(item));
                report(&events);
                events.clear();
            }
        }
        None => {
            let opts = SynthOptions {
                frames: 20,
                points: 8000,
                ..Default::default()
            };
            let walker = Synth::new(Shape::Walker, &opts);
            for t in 0..opts.frames {
                let frame = Frame::new(t, "memory", walker.frame_points(t));
                events.extend(skel.push(frame));
                report(&events);
                events.clear();
            }
        }
    }
    report(&skel.finish());
    Ok(())
}

/// One line per event: what a viewer would do with it.
fn report(events: &[Event]) {
    for e in events {
        match e {
            Event::Skeleton(s) => {
                let sk = s.skeleton();
                let t = sk.topology();
                let what = match s.stage {
                    Stage::Forward => "show (live)",
                    Stage::Final => "replace by final",
                    Stage::Initial => "debug",
                };
                println!(
                    "frame {:3} {:7} {:16} {:4} nodes, {} ends, {} junctions, first id {}",
                    s.frame,
                    format!("{:?}", s.stage).to_lowercase(),
                    what,
                    sk.len(),
                    t.endpoints,
                    t.junctions,
                    sk.ids.first().map_or(String::from("-"), |i| i.to_string())
                );
            }
            Event::Error(err) => println!(
                "frame {:3} error: {}: {}",
                err.frame, err.source, err.message
            ),
            Event::Summary(s) => println!(
                "done: {} frames, {} errors, {:.1} s",
                s.frames, s.errors, s.seconds
            ),
        }
    }
}
