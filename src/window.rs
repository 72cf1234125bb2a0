//! The sliding temporal window: the last `2r + 1` frames of the stream in a
//! ring buffer, releasing frame `s` with its neighbours `s-r..s+r` once frame
//! `s + r` has arrived (or the stream has ended).

use crate::input::FrameError;
use crate::Frame;
use ringbuf::traits::Observer;
use ringbuf::HeapRb;
use std::sync::Arc;

/// One arrival slot of the stream: a frame, or the error that took its place.
pub type Slot = Result<Arc<Frame>, FrameError>;

/// Index of the frame a slot stands for.
pub fn slot_index(s: &Slot) -> usize {
    match s {
        Ok(f) => f.index,
        Err(e) => e.index,
    }
}

/// A frame released by the window, with the readable frames around it.
#[derive(Debug, Clone)]
pub struct Windowed {
    /// The frame `s` (or its error).
    pub center: Slot,
    /// The readable frames among `s-r..s+r`, `s` excluded, in index order.
    pub neighbours: Vec<Arc<Frame>>,
}

/// A ring buffer of the last `2r + 1` slots. Full frames leave memory when
/// they leave the window (the ring drops its `Arc`).
pub struct Window {
    ring: HeapRb<Slot>,
    radius: usize,
    next_center: usize,
}

impl Window {
    /// An empty window of radius `r` (it holds `2r + 1` slots).
    pub fn new(radius: usize) -> Self {
        Window {
            ring: HeapRb::new(2 * radius + 1),
            radius,
            next_center: 0,
        }
    }

    /// The window's radius `r`.
    pub fn radius(&self) -> usize {
        self.radius
    }

    /// Adds the next slot (slots must arrive in index order) and returns the
    /// frames this releases: at most one, frame `index - r`.
    pub fn push(&mut self, slot: Slot) -> Vec<Windowed> {
        let newest = slot_index(&slot);
        self.ring.push_overwrite(slot);
        let mut out = Vec::new();
        while self.next_center + self.radius <= newest {
            out.extend(self.release(self.next_center));
            self.next_center += 1;
        }
        out
    }

    /// Releases every frame still waiting, at the end of the stream.
    pub fn finish(&mut self) -> Vec<Windowed> {
        let last = self.ring.iter().map(slot_index).max();
        let mut out = Vec::new();
        if let Some(last) = last {
            while self.next_center <= last {
                out.extend(self.release(self.next_center));
                self.next_center += 1;
            }
        }
        out
    }

    fn release(&mut self, center: usize) -> Option<Windowed> {
        let r = self.radius;
        let mut c = None;
        let mut neighbours = Vec::new();
        for s in self.ring.iter() {
            let k = slot_index(s);
            if k == center {
                c = Some(s.clone());
            } else if k + r >= center && k <= center + r {
                if let Ok(f) = s {
                    neighbours.push(f.clone());
                }
            }
        }
        neighbours.sort_by_key(|f| f.index);
        c.map(|center| Windowed { center, neighbours })
    }

    /// Slots held now.
    pub fn len(&self) -> usize {
        self.ring.occupied_len()
    }

    /// True when the window holds nothing.
    pub fn is_empty(&self) -> bool {
        self.ring.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slot(i: usize) -> Slot {
        if i == 3 {
            Err(FrameError {
                index: i,
                source: "x".into(),
                message: "bad".into(),
            })
        } else {
            Ok(Arc::new(Frame::new(i, "t", vec![])))
        }
    }

    #[test]
    fn releases_each_frame_once_with_its_neighbours() {
        let mut w = Window::new(2);
        let mut out = Vec::new();
        for i in 0..7 {
            out.extend(w.push(slot(i)));
            assert!(w.len() <= 5);
        }
        out.extend(w.finish());
        let centers: Vec<usize> = out.iter().map(|o| slot_index(&o.center)).collect();
        assert_eq!(centers, (0..7).collect::<Vec<_>>());
        let n4: Vec<usize> = out[4].neighbours.iter().map(|f| f.index).collect();
        assert_eq!(n4, vec![2, 5, 6]);
        let n0: Vec<usize> = out[0].neighbours.iter().map(|f| f.index).collect();
        assert_eq!(n0, vec![1, 2]);
        assert!(out[3].center.is_err());
    }

    #[test]
    fn frame_released_when_r_more_arrive() {
        let mut w = Window::new(2);
        assert!(w.push(slot(0)).is_empty());
        assert!(w.push(slot(1)).is_empty());
        let r = w.push(slot(2));
        assert_eq!(r.len(), 1);
        assert_eq!(slot_index(&r[0].center), 0);
    }
}
