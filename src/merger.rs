//! The segment store and the events it releases: live skeletons become
//! `forward` events at once; when the next key frame (or the end of the
//! stream) closes a segment, its frames get their `final` events. Holds
//! only skeleton-sized data, for the frames since the last key frame.

use crate::config::Mode;
use crate::event::{ErrorEvent, Event, SkeletonEvent, Stage};
use crate::skeleton::Skeleton;
use std::collections::HashMap;

/// What the live path delivers for one readable frame.
#[derive(Debug, Clone)]
pub struct LiveFrame {
    /// Arrival index.
    pub index: usize,
    /// Whether the frame is a key frame.
    pub key: bool,
    /// Valid input points of the frame.
    pub points: usize,
    /// What the reader repaired.
    pub warnings: Vec<String>,
    /// The frame's live skeleton: the spatio-temporal initial skeleton, or
    /// the per-frame skeleton in the `baseline` and `independent` modes.
    pub skeleton: Skeleton,
}

/// One item of the live path, in arrival order.
#[derive(Debug, Clone)]
pub enum Live {
    /// A readable frame.
    Frame(LiveFrame),
    /// A frame that could not be read.
    Error(ErrorEvent),
}

/// The segment store.
pub struct Merger {
    mode: Mode,
    emit_initial: bool,
    /// The key frame that opened the current segment, with its skeleton.
    start: Option<(usize, Skeleton)>,
    /// Frames after it, waiting for their final events.
    segment: Vec<LiveFrame>,
    /// Key skeletons that arrived, by frame.
    keys: HashMap<usize, Skeleton>,
    next_id: u64,
}

impl Merger {
    /// An empty store for a run in `mode`.
    pub fn new(mode: Mode, emit_initial: bool) -> Self {
        Merger {
            mode,
            emit_initial,
            start: None,
            segment: Vec::new(),
            keys: HashMap::new(),
            next_id: 0,
        }
    }

    /// Frames held (skeleton-sized data only).
    pub fn held(&self) -> usize {
        self.segment.len()
    }

    /// The key frame that opened the current segment.
    pub fn segment_start(&self) -> Option<usize> {
        self.start.as_ref().map(|(k, _)| *k)
    }

    fn fresh_ids(&mut self, s: &mut Skeleton) {
        s.ids = (self.next_id..self.next_id + s.len() as u64).collect();
        self.next_id += s.len() as u64;
    }

    fn event(f: &LiveFrame, stage: Stage, skeleton: &Skeleton) -> Event {
        let meta = crate::Frame {
            index: f.index,
            source: String::new(),
            points: Vec::new(),
            warnings: f.warnings.clone(),
        };
        let mut e = SkeletonEvent::new(&meta, stage, f.key, skeleton);
        e.points = f.points;
        Event::Skeleton(e)
    }

    /// The next live item; returns the events it releases.
    pub fn live(&mut self, item: Live) -> Vec<Event> {
        let mut f = match item {
            Live::Error(e) => return vec![Event::Error(e)],
            Live::Frame(f) => f,
        };
        self.fresh_ids(&mut f.skeleton);
        if self.mode != Mode::Initial {
            return vec![Self::event(&f, Stage::Final, &f.skeleton)];
        }
        let mut out = Vec::new();
        if self.emit_initial {
            out.push(Self::event(&f, Stage::Initial, &f.skeleton));
        }
        out.push(Self::event(&f, Stage::Forward, &f.skeleton));
        self.segment.push(f);
        out.extend(self.close_ready());
        out
    }

    /// The key skeleton of frame `index` arrived; returns the events it
    /// releases.
    pub fn key(&mut self, index: usize, mut skeleton: Skeleton) -> Vec<Event> {
        self.fresh_ids(&mut skeleton);
        self.keys.insert(index, skeleton);
        self.close_ready()
    }

    /// Closes every segment whose end key frame has both its live item and
    /// its key skeleton: its frames get their final events, the key frame
    /// its key skeleton, and the key frame starts the next segment.
    fn close_ready(&mut self) -> Vec<Event> {
        let mut out = Vec::new();
        while let Some(end) = self
            .segment
            .iter()
            .position(|f| f.key && self.keys.contains_key(&f.index))
        {
            for f in self.segment.drain(..end) {
                out.push(Self::event(&f, Stage::Final, &f.skeleton));
            }
            let k = self.segment.remove(0);
            let key = self.keys.remove(&k.index).expect("ready key");
            out.push(Self::event(&k, Stage::Final, &key));
            self.start = Some((k.index, key));
        }
        out
    }

    /// End of the stream: whatever is still open becomes final with the
    /// skeletons at hand.
    pub fn finish(&mut self) -> Vec<Event> {
        let mut out = self.close_ready();
        for f in std::mem::take(&mut self.segment) {
            let s = self
                .keys
                .remove(&f.index)
                .unwrap_or_else(|| f.skeleton.clone());
            out.push(Self::event(&f, Stage::Final, &s));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Point;

    fn live(index: usize, key: bool) -> Live {
        Live::Frame(LiveFrame {
            index,
            key,
            points: 10,
            warnings: vec![],
            skeleton: Skeleton::new(
                vec![Point::origin(), Point::new(1.0, 0.0, 0.0)],
                vec![[0, 1]],
            ),
        })
    }

    fn finals(ev: &[Event]) -> Vec<usize> {
        ev.iter()
            .filter_map(|e| match e {
                Event::Skeleton(s) if s.stage == Stage::Final => Some(s.frame),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn segments_close_on_key_frames_and_every_frame_is_final_once() {
        let mut m = Merger::new(Mode::Initial, false);
        let key = || Skeleton::new(vec![Point::origin(); 3], vec![[0, 1], [1, 2]]);
        let mut all = Vec::new();
        all.extend(m.live(live(0, true)));
        assert!(finals(&all).is_empty(), "key 0 not extracted yet");
        all.extend(m.live(live(1, false)));
        all.extend(m.key(0, key()));
        assert_eq!(finals(&all), vec![0]);
        all.extend(m.live(live(2, false)));
        all.extend(m.live(live(3, true)));
        all.extend(m.live(live(4, false)));
        assert_eq!(finals(&all), vec![0]);
        all.extend(m.key(3, key()));
        assert_eq!(finals(&all), vec![0, 1, 2, 3]);
        all.extend(m.live(live(5, true)));
        all.extend(m.finish());
        assert_eq!(finals(&all), vec![0, 1, 2, 3, 4, 5]);
        let key_final = all.iter().find_map(|e| match e {
            Event::Skeleton(s) if s.stage == Stage::Final && s.frame == 3 => Some(s.nodes.len()),
            _ => None,
        });
        assert_eq!(
            key_final,
            Some(3),
            "a key frame's final is its key skeleton"
        );
        assert_eq!(m.held(), 0);
    }
}
