//! Output events (DESIGN.md "Events"): one JSON object a line on stdout.

use crate::types::skeleton::Skeleton;
use crate::types::Point;
use serde::{Deserialize, Serialize};
use std::io::{self, BufRead, Write};

/// Which pass produced a skeleton event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// Spatio-temporal initial skeleton, possibly incomplete (debug output).
    Initial,
    /// Provisional skeleton from forward propagation, written live.
    Forward,
    /// Authoritative skeleton; exactly one per successfully read frame.
    Final,
}

/// The skeleton of one frame, as written on the event stream.
///
/// Fields after `ids` are additions to DESIGN.md's schema: old readers
/// ignore them, and a reader of this crate accepts events without them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkeletonEvent {
    /// 0-based arrival index of the frame.
    pub frame: usize,
    /// Which pass produced it.
    pub stage: Stage,
    /// Whether the frame is a key frame.
    pub key: bool,
    /// Node positions (input units).
    pub nodes: Vec<[f64; 3]>,
    /// Undirected edges between node indices.
    pub edges: Vec<[usize; 2]>,
    /// Persistent id of each node.
    pub ids: Vec<u64>,
    /// Valid input points the frame had (added to the DESIGN.md schema, like
    /// `loops` and `components`; readers that do not know it ignore it).
    #[serde(default)]
    pub points: usize,
    /// Independent cycles of the graph (`|E| - |V| + components`).
    /// Added to the DESIGN.md schema; readers that do not know it ignore it.
    #[serde(default)]
    pub loops: usize,
    /// Connected components of the graph (added field, like `loops`).
    #[serde(default)]
    pub components: usize,
    /// What was repaired in this frame, if anything.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// A frame that could not be read or processed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorEvent {
    /// 0-based arrival index of the frame (or of the slot it would have had).
    pub frame: usize,
    /// File path or `stdin#k`.
    pub source: String,
    /// What went wrong, for a person.
    pub message: String,
}

/// The last event of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryEvent {
    /// Frames seen (skeletons plus errors).
    pub frames: usize,
    /// Frames that ended in an error event.
    pub errors: usize,
    /// Wall-clock time of the run.
    pub seconds: f64,
    /// Whether the run was interrupted (a signal) before its input ended;
    /// every frame read still has its `final` or `error` event.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
}

/// One line of the event stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Event {
    /// A frame's skeleton.
    Skeleton(SkeletonEvent),
    /// A frame that failed.
    Error(ErrorEvent),
    /// End of the run.
    Summary(SummaryEvent),
}

impl SkeletonEvent {
    /// The event for `skeleton` of frame `frame`.
    pub fn new(frame: &crate::types::Frame, stage: Stage, key: bool, skeleton: &Skeleton) -> Self {
        let topo = skeleton.topology();
        SkeletonEvent {
            frame: frame.index,
            stage,
            key,
            nodes: skeleton.nodes.iter().map(|p| [p.x, p.y, p.z]).collect(),
            edges: skeleton.edges.clone(),
            ids: skeleton.ids.clone(),
            loops: topo.loops,
            points: frame.points.len(),
            components: topo.components,
            warnings: frame.warnings.clone(),
        }
    }

    /// The skeleton this event carries. Missing or short `ids` are filled
    /// with fresh ones; out-of-range edges are dropped.
    pub fn skeleton(&self) -> Skeleton {
        let nodes: Vec<Point> = self
            .nodes
            .iter()
            .map(|&[x, y, z]| Point::new(x, y, z))
            .collect();
        let n = nodes.len();
        let edges = self
            .edges
            .iter()
            .copied()
            .filter(|&[a, b]| a < n && b < n && a != b)
            .collect();
        let mut ids = self.ids.clone();
        ids.resize(n, u64::MAX);
        ids.truncate(n);
        Skeleton { nodes, edges, ids }
    }
}

/// One event as a line of the stream: its JSON and a newline.
pub fn event_line(event: &Event) -> io::Result<Vec<u8>> {
    let mut line = serde_json::to_vec(event).map_err(io::Error::other)?;
    line.push(b'\n');
    Ok(line)
}

/// Writes one event as a JSON line and flushes, so a reader of the stream
/// sees it at once.
pub fn write_event(out: &mut impl Write, event: &Event) -> io::Result<()> {
    // Serialised first, so a failing writer's error (a closed pipe) comes
    // back as it is, not wrapped in a serialisation error.
    let line = event_line(event)?;
    write_line(out, &line)
}

/// Writes a line made by [`event_line`] and flushes (as [`write_event`]
/// does, for a caller that also hands the line on).
pub fn write_line(out: &mut impl Write, line: &[u8]) -> io::Result<()> {
    out.write_all(line)?;
    out.flush()
}

/// Reads an NDJSON event stream; `source` names it in errors (a path, or
/// `stdin`). Blank lines are skipped; a line that is not an event is an
/// error naming its line number.
pub fn read_events(input: impl BufRead, source: &str) -> crate::Result<Vec<Event>> {
    let mut out = Vec::new();
    for (k, line) in input.lines().enumerate() {
        let at = || format!("{source}, line {}", k + 1);
        let line = line.map_err(|e| crate::Error::io(at(), e))?;
        if line.trim().is_empty() {
            continue;
        }
        out.push(serde_json::from_str(&line).map_err(|e| crate::Error::format(at(), e))?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_matches_design_schema() {
        let s = Skeleton::new(
            vec![Point::new(0.0, 1.0, 2.0), Point::new(1.0, 1.0, 2.0)],
            vec![[0, 1]],
        );
        let f = crate::types::Frame::new(3, "t", vec![Point::origin(); 5]);
        let e = Event::Skeleton(SkeletonEvent::new(&f, Stage::Final, true, &s));
        let mut buf = Vec::new();
        write_event(&mut buf, &e).unwrap();
        let line = String::from_utf8(buf.clone()).unwrap();
        assert!(
            line.starts_with(
                r#"{"type":"skeleton","frame":3,"stage":"final","key":true,"nodes":[[0.0,1.0,2.0]"#
            ),
            "{line}"
        );
        assert!(!line.contains("warnings"));
        let back = read_events(&buf[..], "test").unwrap();
        assert_eq!(back, vec![e]);
        let err: Event =
            serde_json::from_str(r#"{"type":"error","frame":13,"source":"a.ply","message":"m"}"#)
                .unwrap();
        assert!(matches!(err, Event::Error(_)));
        let old: Event = serde_json::from_str(
            r#"{"type":"skeleton","frame":1,"stage":"forward","key":false,"nodes":[],"edges":[],"ids":[]}"#,
        )
        .unwrap();
        assert!(matches!(old, Event::Skeleton(_)));
    }
}
