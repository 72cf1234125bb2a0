//! The sliding temporal window: the last `2r + 1` frames of the stream in a
//! ring buffer (ringbuf), each rigidly pre-aligned to the frame before it;
//! frame `s` is released with its neighbours `s-r..s+r`, their rigid
//! motions onto `s` and their residuals `D_ts`, once frame `s + r` has
//! arrived (or the stream has ended).

use crate::geometry::icp::{align, residual, Alignment, IcpParams, Rigid};
use crate::geometry::kdtree::PointTree;
use crate::input::FrameError;
use crate::types::{Frame, Point};
use ringbuf::traits::Observer;
use ringbuf::HeapRb;
use std::sync::Arc;

/// A frame in the window, with what every stage after it reuses: its k-d
/// tree, a coarse subsample with its inverse densities (for the
/// spatio-temporal median), and its alignment to the previous readable
/// frame.
pub struct WindowFrame {
    /// The frame.
    pub frame: Frame,
    /// Bounding-box diagonal (input units).
    pub diag: f64,
    /// k-d tree over `frame.points`.
    pub tree: PointTree,
    /// Evenly strided subsample of the points.
    pub coarse: Vec<Point>,
    /// k-d tree over `coarse`.
    pub coarse_tree: PointTree,
    /// Inverse density of each coarse point ([`crate::median::l1_median::inverse_density`]).
    pub coarse_inv_density: Vec<f64>,
    /// Index of the previous readable frame and the alignment of this frame
    /// onto it; `None` for the first frame of the stream.
    pub to_prev: Option<(usize, Alignment)>,
}

impl std::fmt::Debug for WindowFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WindowFrame")
            .field("index", &self.frame.index)
            .field("points", &self.frame.points.len())
            .field("to_prev", &self.to_prev)
            .finish()
    }
}

/// How the window prepares frames.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindowParams {
    /// Window radius `r`, in frames.
    pub radius: usize,
    /// Points in each frame's coarse subsample.
    pub coarse_points: usize,
    /// Radius of the coarse density weights, fraction of the diagonal.
    pub density_radius: f64,
    /// Rigid pre-alignment.
    pub icp: IcpParams,
}

impl Default for WindowParams {
    fn default() -> Self {
        WindowParams {
            radius: 2,
            coarse_points: 2000,
            density_radius: 0.08,
            icp: IcpParams::default(),
        }
    }
}

impl WindowFrame {
    /// Prepares `frame`: tree, coarse subsample and densities, and ICP onto
    /// `prev` (the previous readable frame), starting from the motion `prev`
    /// had onto its own predecessor.
    pub fn new(frame: Frame, prev: Option<&WindowFrame>, p: &WindowParams) -> Self {
        let diag = frame.diagonal();
        let tree = PointTree::new(&frame.points);
        let coarse = crate::geometry::icp::strided(&frame.points, p.coarse_points);
        let ctree = PointTree::new(&coarse);
        let coarse_inv_density =
            crate::median::l1_median::inverse_density(&coarse, &ctree, p.density_radius * diag);
        let to_prev = prev.map(|q| {
            // Start from the motion between the two frames before: a body
            // that keeps walking keeps moving about the same way.
            let init = q.to_prev.map_or(Rigid::identity(), |(_, a)| a.transform);
            (
                q.frame.index,
                align(&frame.points, &q.tree, &q.frame.points, init, diag, &p.icp),
            )
        });
        WindowFrame {
            frame,
            diag,
            tree,
            coarse,
            coarse_tree: ctree,
            coarse_inv_density,
            to_prev,
        }
    }
}

/// One arrival slot of the stream: a frame, or the error that took its place.
pub type Slot = Result<Arc<WindowFrame>, FrameError>;

/// Index of the frame a slot stands for.
pub fn slot_index(s: &Slot) -> usize {
    match s {
        Ok(f) => f.frame.index,
        Err(e) => e.index,
    }
}

/// A neighbour of a released frame.
#[derive(Debug, Clone)]
pub struct Neighbour {
    /// The neighbouring frame `t`.
    pub frame: Arc<WindowFrame>,
    /// Rigid motion taking frame `t` onto the released frame `s`.
    pub to_center: Rigid,
    /// Residual `D_ts` of that motion (input units).
    pub residual: f64,
}

/// A frame released by the window, with the readable frames around it.
#[derive(Debug, Clone)]
pub struct Windowed {
    /// The frame `s` (or its error).
    pub center: Slot,
    /// The readable frames among `s-r..s+r`, `s` excluded, in index order.
    pub neighbours: Vec<Neighbour>,
}

/// A ring buffer of the last `2r + 1` slots. Full frames leave memory when
/// they leave the window (the ring drops its `Arc`).
pub struct Window {
    ring: HeapRb<Slot>,
    params: WindowParams,
    next_center: usize,
    last: Option<Arc<WindowFrame>>,
}

impl Window {
    /// An empty window (it holds `2r + 1` slots).
    pub fn new(params: WindowParams) -> Self {
        Window {
            ring: HeapRb::new(2 * params.radius + 1),
            params,
            next_center: 0,
            last: None,
        }
    }

    /// The window's radius `r`.
    pub fn radius(&self) -> usize {
        self.params.radius
    }

    /// The newest readable frame, which the next frame aligns to.
    pub fn last_frame(&self) -> Option<&Arc<WindowFrame>> {
        self.last.as_ref()
    }

    /// Adds the next slot (slots must arrive in index order) and returns the
    /// frames this releases: at most one, frame `index - r`.
    pub fn push(&mut self, slot: Slot) -> Vec<Windowed> {
        let newest = slot_index(&slot);
        if let Ok(f) = &slot {
            self.last = Some(f.clone());
        }
        self.ring.push_overwrite(slot);
        let mut out = Vec::new();
        while self.next_center + self.params.radius <= newest {
            out.extend(self.release(self.next_center));
            self.next_center += 1;
        }
        out
    }

    /// Adds the next item read: a frame is prepared ([`WindowFrame::new`],
    /// aligned to the newest readable frame), an error takes its slot;
    /// returns the frames this releases.
    pub fn push_read(&mut self, item: Result<Frame, FrameError>) -> Vec<Windowed> {
        let slot = item.map(|f| Arc::new(WindowFrame::new(f, self.last.as_deref(), &self.params)));
        self.push(slot)
    }

    /// A whole in-memory sequence through a fresh window: every released
    /// frame, in order (for tools and tests that hold the sequence).
    pub fn run(frames: impl IntoIterator<Item = Frame>, params: WindowParams) -> Vec<Windowed> {
        let mut w = Window::new(params);
        let mut out = Vec::new();
        for f in frames {
            out.extend(w.push_read(Ok(f)));
        }
        out.extend(w.finish());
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
        let r = self.params.radius;
        let slots: Vec<Slot> = self.ring.iter().cloned().collect();
        let c = slots.iter().find(|s| slot_index(s) == center)?.clone();
        let mut neighbours = Vec::new();
        if let Ok(cf) = &c {
            let frames: Vec<&Arc<WindowFrame>> =
                slots.iter().filter_map(|s| s.as_ref().ok()).collect();
            for f in &frames {
                let k = f.frame.index;
                if k == center || k + r < center || k > center + r {
                    continue;
                }
                let Some(to_center) = motion(&frames, k, center) else {
                    continue;
                };
                let residual = residual(
                    &f.frame.points,
                    &cf.tree,
                    &cf.frame.points,
                    &to_center,
                    &self.params.icp,
                );
                neighbours.push(Neighbour {
                    frame: (*f).clone(),
                    to_center,
                    residual,
                });
            }
            neighbours.sort_by_key(|n| n.frame.frame.index);
        }
        Some(Windowed {
            center: c,
            neighbours,
        })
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

/// The rigid motion taking frame `from` onto frame `to`, composed from the
/// frames' alignments to their predecessors; `None` if the chain of
/// alignments between them leaves the window.
fn motion(frames: &[&Arc<WindowFrame>], from: usize, to: usize) -> Option<Rigid> {
    let get = |k: usize| frames.iter().find(|f| f.frame.index == k);
    let (hi, lo) = if from > to { (from, to) } else { (to, from) };
    let mut t = Rigid::identity();
    let mut k = hi;
    while k > lo {
        let (prev, a) = get(k)?.to_prev?;
        t = a.transform.then_after(&t);
        k = prev;
    }
    (k == lo).then(|| if from > to { t } else { t.inverse() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(i: usize, dx: f64) -> Frame {
        let pts = (0..2000)
            .map(|k| {
                let f = k as f64;
                Point::new(
                    (f * 0.754).fract() + dx,
                    (f * 0.569).fract(),
                    (f * 0.347).fract() * 0.5,
                )
            })
            .collect();
        Frame::new(i, "t", pts)
    }

    fn run(n: usize, bad: usize) -> Vec<Windowed> {
        let p = WindowParams::default();
        let mut w = Window::new(p);
        let mut out = Vec::new();
        for i in 0..n {
            let slot = if i == bad {
                Err(FrameError {
                    index: i,
                    source: "x".into(),
                    message: "bad".into(),
                })
            } else {
                let prev = w.last_frame().cloned();
                Ok(Arc::new(WindowFrame::new(
                    frame(i, 0.01 * i as f64),
                    prev.as_deref(),
                    &p,
                )))
            };
            out.extend(w.push(slot));
            assert!(w.len() <= 5);
        }
        out.extend(w.finish());
        out
    }

    #[test]
    fn releases_each_frame_once_with_its_neighbours() {
        let out = run(7, 3);
        let centers: Vec<usize> = out.iter().map(|o| slot_index(&o.center)).collect();
        assert_eq!(centers, (0..7).collect::<Vec<_>>());
        let idx = |k: usize| {
            out[k]
                .neighbours
                .iter()
                .map(|n| n.frame.frame.index)
                .collect::<Vec<_>>()
        };
        assert_eq!(idx(4), vec![2, 5, 6]);
        assert_eq!(idx(0), vec![1, 2]);
        assert!(out[3].center.is_err());
    }

    #[test]
    fn neighbours_come_with_their_motion_onto_the_centre() {
        let out = run(7, 99);
        // Frame t is frame s shifted by 0.01 (t - s) along x.
        for n in &out[3].neighbours {
            let dt = n.frame.frame.index as f64 - 3.0;
            let moved = n.to_center.apply(&Point::new(0.5, 0.5, 0.25));
            assert!((moved.x - (0.5 - 0.01 * dt)).abs() < 2e-3, "{dt}: {moved}");
            assert!(n.residual < 0.02, "{}", n.residual);
        }
    }
}
