//! A closed segment's backward pass (the paper's §5.5): the closing key
//! skeleton propagated back through the segment, each frame's final
//! skeleton combined from its forward and backward ones, then smoothed
//! along each body point's path in time.

use crate::output::event::{Event, Stage};
use crate::propagate::combine::{combine, thinned_to_known};
use crate::propagate::segment::{Entry, LiveFrame, SegmentParams, SegmentStore};
use crate::propagate::step::{motion_from, motion_to_prev, step_from};
use crate::propagate::track::Cloud;
use crate::register::moved;
use crate::types::skeleton::Skeleton;
use crate::types::Mode;
use crate::types::Point;
use std::collections::HashMap;
use std::sync::Arc;

/// A closed segment whose final skeletons are still to be computed: the
/// backward pass from its closing key frame and its combination with the
/// forward pass (§5.5), then the smoothing along each body point's path.
/// Everything it needs is in it (the frames' live items and forward
/// skeletons, both key skeletons), so it can run on another thread while
/// the store propagates the next segment.
pub struct Closing {
    pub(crate) p: SegmentParams,
    /// The key frame that opened the segment, with its skeleton.
    pub(crate) start: Option<(usize, Skeleton)>,
    /// The segment's frames before its closing key frame.
    pub(crate) before: Vec<Entry>,
    /// The closing key skeleton (with its ids).
    pub(crate) key: Skeleton,
    /// The closing key frame's live item.
    pub(crate) kf: LiveFrame,
    /// Whether the forward pass's graph serves the whole segment: it
    /// reached the closing key frame with the key's skeleton, or the key
    /// was drawn on it ([`extended_key`], [`completed_key`]).
    pub(crate) agreed: bool,
    /// The closing key skeleton's radii, by id.
    pub(crate) key_radii: HashMap<u64, f64>,
}

impl std::fmt::Debug for Closing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Closing({} frames to {})",
            self.before.len(),
            self.kf.index
        )
    }
}

impl Closing {
    /// Frames whose final events [`Self::run`] gives: the segment's, in
    /// order, its closing key frame last.
    pub fn frames(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.before.iter().map(|e| e.live.index).collect();
        v.push(self.kf.index);
        v
    }

    /// The segment's final events, in frame order, its closing key frame
    /// last.
    pub fn run(self) -> Vec<Event> {
        let Closing {
            p,
            start,
            mut before,
            key,
            kf,
            agreed,
            key_radii,
        } = self;
        let k = kf.index;
        let propagating = p.mode == Mode::Propagate;
        let mut out = Vec::new();
        if propagating && !p.forward_only && !before.is_empty() {
            // Backward from the key frame, then combine with forward.
            let mut finals = Vec::with_capacity(before.len());
            // Per frame (backward order until reversed below): whether its
            // final skeleton is drawn on the forward pass's graph.
            let mut on_forward = Vec::with_capacity(before.len());
            let mut back = key.clone();
            let mut later = kf.clone();
            // A part only the backward pass has (a branch that grew in) is
            // added back in time from the closing key frame for as long as
            // the frames support it, and not again before the first frame
            // that does not: a branch appears once, it does not flicker.
            let mut growing = true;
            // The ids of what was added to the later frame's final: an
            // earlier frame keeps only those (the part shrinks back in
            // time, as a branch that grows in does; it does not come and
            // go).
            let mut added_later: Option<std::collections::HashSet<u64>> = None;
            // And the endpoints they added ([`addition`]).
            let mut ends_added_later: Option<usize> = None;
            // The frames that added parts, to be undone if too few.
            let mut run = AddedRun::default();
            // A frame's cloud is done with once the pass has stepped from it
            // to the frame before: dropped then, the segment's clouds (most
            // of what it holds) leave memory as the pass goes, not after it.
            let spent = Arc::new(Cloud::new(&[], &p.track));
            for i in (0..before.len()).rev() {
                if let Some(next) = before.get_mut(i + 1) {
                    next.live.cloud = spent.clone();
                }
                let e = &before[i];
                let t = motion_to_prev(&later, e.live.index);
                back = step_from(
                    &p,
                    &back,
                    t,
                    Some(&later.cloud),
                    &e.live,
                    true,
                    &key_radii,
                    &mut |_, _| {},
                );
                let support = p.propagate.support * e.live.diag;
                // How far along the segment the frame is: 0 at its opening
                // key frame, 1 at the closing one.
                let along = match start.as_ref().map(|(k1, _)| *k1) {
                    Some(k1) if k > k1 => (e.live.index - k1) as f64 / (k - k1) as f64,
                    _ => 1.0,
                };
                // When the forward pass arrived at another topology than
                // the closing key's (it lost or tore a part on the way),
                // the graph of the nearer key: forward's in the first half
                // of the segment, backward's in the second.
                let forward_graph = agreed || along <= 0.5;
                let (base, other, weight) = if forward_graph {
                    (&e.forward, &back, along)
                } else {
                    (&back, &e.forward, 1.0 - along)
                };
                // On the backward graph (the closing key's) nothing is
                // added: a part only the forward pass has is one the key
                // frame does not show.
                let adding = forward_graph && growing;
                // Of what only the backward pass has, what the later frame
                // had added: pieces it did not have are not candidates.
                let other = match (&added_later, adding) {
                    (Some(had), true) => &grown_no_further(other, base, had),
                    _ => other,
                };
                let mut combined = combine(
                    base,
                    other,
                    weight,
                    &e.live.cloud.tree,
                    e.live.diag,
                    adding.then_some(support),
                    &p.register,
                );
                if adding {
                    let new_ids = added_ids(&combined, base);
                    let without = |s: &Skeleton| {
                        let keep: Vec<bool> =
                            s.ids.iter().map(|id| !new_ids.contains(id)).collect();
                        crate::geometry::graph_ops::keep_nodes(s, &keep)
                    };
                    if ends_added_later.is_none() {
                        let later_final = finals.last().unwrap_or(&key);
                        run.breaks =
                            !new_ids.is_empty() && combined.topology() != later_final.topology();
                    }
                    match addition(&combined, base, ends_added_later) {
                        Addition::Kept(added) => {
                            if !new_ids.is_empty() {
                                run.frames
                                    .push((finals.len(), p.shown(&without(&combined))));
                            }
                            added_later = Some(new_ids);
                            ends_added_later = Some(added);
                        }
                        // The blend on base's graph alone: its ids.
                        Addition::Dropped => combined = without(&combined),
                    }
                }
                // On the closing key's graph, a part the live skeleton
                // carried with fewer nodes is drawn with those
                // ([`thinned_to_known`]): the key's finer sampling of it would
                // replace the ids a live viewer showed with new ones.
                if !forward_graph {
                    let live: std::collections::HashSet<u64> =
                        e.forward.ids.iter().copied().collect();
                    let known: Vec<bool> =
                        combined.ids.iter().map(|id| live.contains(id)).collect();
                    combined = thinned_to_known(&combined, &known);
                }
                let combined = p.shown(&combined);
                growing &= !forward_graph || combined.len() > base.len();
                finals.push(combined);
                on_forward.push(forward_graph);
                later = e.live.clone();
            }
            run.undo_if_brief(&mut finals);
            let mut finals: Vec<Skeleton> = finals.into_iter().rev().collect();
            on_forward.reverse();
            for _ in 0..p.propagate.time_smoothing {
                finals = smoothed_segment(
                    start.as_ref(),
                    &before,
                    &finals,
                    &on_forward,
                    (&kf, &key, agreed),
                );
            }
            for (e, s) in before.iter().zip(&finals) {
                out.push(SegmentStore::event(&e.live, Stage::Final, s));
            }
        } else {
            for e in &before {
                let s = if propagating {
                    p.shown(&e.forward)
                } else {
                    e.live.skeleton.clone()
                };
                out.push(SegmentStore::event(&e.live, Stage::Final, &s));
            }
        }
        out.push(SegmentStore::event(&kf, Stage::Final, &key));
        out
    }
}

/// What becomes of the parts [`combine`] added to a frame's final skeleton
/// on the forward pass's graph going back in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Addition {
    /// Kept: they add this many endpoints.
    Kept(usize),
    /// Left out of this frame.
    Dropped,
}

/// [`Addition`] for `combined` (a frame's final skeleton drawn on `base`)
/// when the later frame added `ends_added_later` endpoints (`None`: this
/// is the first frame to add). A frame adds as many endpoints as the later
/// one or none, so that several such parts (the closing key's other
/// tentacle tips) go in one frame, one change of topology, not one a
/// frame.
fn addition(combined: &Skeleton, base: &Skeleton, ends_added_later: Option<usize>) -> Addition {
    let ends = |s: &Skeleton| s.topology().endpoints;
    let added = ends(combined).saturating_sub(ends(base));
    match ends_added_later {
        Some(later) if added < later => Addition::Dropped,
        _ => Addition::Kept(added),
    }
}

/// Fewest frames a part the backward pass adds is kept for when adding it
/// changes the topology where it meets the later frames (about a quarter
/// of a second of a capture): shorter, it is a flicker, two changes of
/// topology (where it begins and where the frames switch graphs) within a
/// few frames where leaving it out makes one.
pub const MIN_ADDED_FRAMES: usize = 8;

/// The frames of a backward pass that added parts to their final
/// skeletons, from the first to add (next to the closing key frame or to
/// the first frame on the backward pass's graph) back in time.
#[derive(Debug, Default)]
struct AddedRun {
    /// Whether the first frame's skeleton with its additions has another
    /// topology than the later frame's final skeleton.
    breaks: bool,
    /// Each frame's place among the finals and its final skeleton without
    /// the additions.
    frames: Vec<(usize, Skeleton)>,
}

impl AddedRun {
    /// Puts back the finals without their additions when the run
    /// [`AddedRun::breaks`] the later topology and is shorter than
    /// [`MIN_ADDED_FRAMES`].
    fn undo_if_brief(self, finals: &mut [Skeleton]) {
        if self.breaks && self.frames.len() < MIN_ADDED_FRAMES {
            for (i, s) in self.frames {
                finals[i] = s;
            }
        }
    }
}

/// The ids of `combined` that `base` (the skeleton it was combined on)
/// does not have: what [`combine`] added.
fn added_ids(combined: &Skeleton, base: &Skeleton) -> std::collections::HashSet<u64> {
    let known: std::collections::HashSet<u64> = base.ids.iter().copied().collect();
    combined
        .ids
        .iter()
        .copied()
        .filter(|id| !known.contains(id))
        .collect()
}

/// `s` (a skeleton sharing ids with `base`: the backward pass's, whose
/// parts [`combine`] may add to `base`) without the nodes whose ids are
/// neither `base`'s nor in `later` (what was added to the next frame's
/// final skeleton), and without those then cut off from `base`'s ids:
/// what is left for `combine` to add is what the later frame had, so
/// going back in time from the closing key frame an added part only
/// shrinks. Without this rule the added branches came and went from
/// frame to frame, and the topology flipped with them.
fn grown_no_further(
    s: &Skeleton,
    base: &Skeleton,
    later: &std::collections::HashSet<u64>,
) -> Skeleton {
    let known: std::collections::HashSet<u64> = base.ids.iter().copied().collect();
    let allowed: Vec<bool> = s
        .ids
        .iter()
        .map(|id| known.contains(id) || later.contains(id))
        .collect();
    // Reached from nodes with base's ids through allowed nodes.
    let adj = s.adjacency();
    let mut keep: Vec<bool> = s.ids.iter().map(|id| known.contains(id)).collect();
    let mut stack: Vec<usize> = (0..s.len()).filter(|&i| keep[i]).collect();
    while let Some(i) = stack.pop() {
        for &j in &adj[i] {
            if allowed[j] && !keep[j] {
                keep[j] = true;
                stack.push(j);
            }
        }
    }
    crate::geometry::graph_ops::keep_nodes(s, &keep)
}

/// [`smoothed_in_time`] for every frame of a closing segment (`before`,
/// with its final skeletons `finals`), between the opening key skeleton
/// (`start`) and the closing one (`key` of live frame `kf`, and whether
/// the forward pass's graph serves the whole segment, `agreed`), which
/// stay as they are. A frame's neighbour counts only when it is drawn on
/// the same graph. `on_forward`, per frame: on the forward pass's graph,
/// which descends from the opening key (as the closing key does too when
/// `agreed`), or else on the backward pass's, which descends from the
/// closing key. Across the change from one graph to the other an id may
/// name another body point, and averaging the two pulls nodes into
/// zigzags. (A segment shorter than the merger's `rebase_lag` has forward
/// skeletons that still descend from the key before the opening one; its
/// first frame is then smoothed with an opening key of another graph, as
/// if without this rule.)
fn smoothed_segment(
    start: Option<&(usize, Skeleton)>,
    before: &[Entry],
    finals: &[Skeleton],
    on_forward: &[bool],
    (kf, key, agreed): (&LiveFrame, &Skeleton, bool),
) -> Vec<Skeleton> {
    (0..finals.len())
        .map(|i| {
            let live = &before[i].live;
            let prev = match i {
                0 => start
                    .filter(|_| on_forward[0])
                    .and_then(|(k1, s)| motion_from(*k1, live).map(|t| moved(s, &t))),
                _ => motion_from(before[i - 1].live.index, live)
                    .filter(|_| on_forward[i - 1] == on_forward[i])
                    .map(|t| moved(&finals[i - 1], &t)),
            };
            let (next_live, next, same) = match before.get(i + 1) {
                Some(e) => (&e.live, &finals[i + 1], on_forward[i + 1] == on_forward[i]),
                None => (kf, key, agreed || !on_forward[i]),
            };
            let next = motion_to_prev(next_live, live.index)
                .filter(|_| same)
                .map(|t| moved(next, &t));
            smoothed_in_time(&finals[i], prev.as_ref(), next.as_ref())
        })
        .collect()
}

/// One step of a filter along every body point's path (beyond the paper):
/// each node of `s` moves to `(p⁻ + 2 p + p⁺) / 4`, where `p⁻` and `p⁺`
/// are the nodes with its id in the frames before and after (already moved
/// into this frame by the frames' rigid motion; a missing one counts as
/// `p`). Ids persist along the propagation, so this smooths each body
/// point's path in time: a limb swinging at a steady rate keeps its place
/// (the two neighbours' offsets cancel), frame-to-frame flicker does not.
pub fn smoothed_in_time(
    s: &Skeleton,
    prev: Option<&Skeleton>,
    next: Option<&Skeleton>,
) -> Skeleton {
    let index = |o: Option<&Skeleton>| -> HashMap<u64, Point> {
        o.map(|o| o.ids.iter().copied().zip(o.nodes.iter().copied()).collect())
            .unwrap_or_default()
    };
    let (before, after) = (index(prev), index(next));
    let nodes = s
        .ids
        .iter()
        .zip(&s.nodes)
        .map(|(id, p)| {
            let a = before.get(id).unwrap_or(p);
            let b = after.get(id).unwrap_or(p);
            Point::from((a.coords + p.coords * 2.0 + b.coords) / 4.0)
        })
        .collect();
    Skeleton { nodes, ..s.clone() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::test_shapes::line;
    use crate::propagate::segment::{tests::live, Live};

    #[test]
    fn smoothing_in_time_keeps_steady_motion_and_halves_flicker() {
        // Steady motion: frames at y = 0, 0.01, 0.02.
        let (a, b, c) = (line(5, 0.0), line(5, 0.01), line(5, 0.02));
        let s = smoothed_in_time(&b, Some(&a), Some(&c));
        assert!(s.nodes.iter().all(|p| (p.y - 0.01).abs() < 1e-12));
        // Flicker: the middle frame off by 0.01 between two at 0.
        let s = smoothed_in_time(&line(5, 0.01), Some(&a), Some(&a));
        assert!(s.nodes.iter().all(|p| (p.y - 0.005).abs() < 1e-12));
        // Ids the neighbours lack count as the node itself; the graph stays.
        let mut other = line(5, 0.02);
        other.ids = (100..105).collect();
        let s = smoothed_in_time(&b, Some(&other), None);
        assert_eq!(s.nodes, b.nodes);
        assert_eq!(s.edges, b.edges);
    }

    #[test]
    fn smoothing_in_time_does_not_reach_across_a_change_of_graph() {
        // Frames 1 and 2 on the forward pass's graph, 3 on the backward
        // pass's, whose ids name other points (here 0.1 away): frame 2 is
        // smoothed with frame 1 alone, frame 3 with the closing key alone.
        let entry = |i: usize, y: f64| {
            let Live::Frame(live) = live(i, false) else {
                unreachable!()
            };
            Entry {
                live,
                forward: line(5, y),
            }
        };
        let before = [entry(1, 0.0), entry(2, 0.0), entry(3, 0.1)];
        let finals: Vec<Skeleton> = before.iter().map(|e| e.forward.clone()).collect();
        let Live::Frame(kf) = live(4, true) else {
            unreachable!()
        };
        let start = (0, line(5, 0.0));
        let key = line(5, 0.1);
        let smoothed = |on_forward: &[bool], agreed: bool| {
            smoothed_segment(
                Some(&start),
                &before,
                &finals,
                on_forward,
                (&kf, &key, agreed),
            )
        };
        let out = smoothed(&[true, true, false], false);
        let ys = |s: &Skeleton| s.nodes.iter().map(|p| p.y).collect::<Vec<_>>();
        assert_eq!(ys(&out[1]), vec![0.0; 5]);
        assert_eq!(ys(&out[2]), vec![0.1; 5]);
        // Agreed, every frame on one graph: frame 2 is pulled towards 3.
        let out = smoothed(&[true, true, true], true);
        assert!(out[1].nodes.iter().all(|p| (p.y - 0.025).abs() < 1e-12));
    }

    #[test]
    fn an_added_part_only_shrinks_back_in_time() {
        // Base: a line of 5 (ids 0..5); added: a branch 100-101-102 at
        // node 2 and one 200-201 at node 4.
        let base = line(5, 0.0);
        let mut combined = base.clone();
        let at = |x: f64, y: f64| Point::new(x, y, 0.0);
        for (id, p, parent) in [
            (100, at(0.5, 0.1), 2),
            (101, at(0.5, 0.2), 5),
            (102, at(0.5, 0.3), 6),
            (200, at(1.0, 0.1), 4),
            (201, at(1.0, 0.2), 8),
        ] {
            combined.edges.push([parent, combined.nodes.len()]);
            combined.nodes.push(p);
            combined.ids.push(id);
        }
        let ids = |s: &Skeleton| {
            let mut v = s.ids.clone();
            v.sort_unstable();
            v
        };
        // The later frame had 100 and 101: 102 and the other branch go.
        let later = [100, 101].into_iter().collect();
        let out = grown_no_further(&combined, &base, &later);
        assert_eq!(ids(&out), vec![0, 1, 2, 3, 4, 100, 101]);
        assert_eq!(out.topology().components, 1);
        // 101 and 102 without 100 are cut off from the base: they go too.
        let later = [101, 102].into_iter().collect();
        assert_eq!(
            ids(&grown_no_further(&combined, &base, &later)),
            vec![0, 1, 2, 3, 4]
        );
        assert_eq!(
            added_ids(&combined, &base),
            [100, 101, 102, 200, 201].into_iter().collect()
        );
    }

    #[test]
    fn a_brief_addition_that_breaks_the_later_topology_is_undone() {
        // Finals: a line of 5 with a branch 100-101 at node 2 added; each
        // frame's final without it is the line.
        let base = line(5, 0.0);
        let mut combined = base.clone();
        for (id, p, parent) in [
            (100, Point::new(0.5, 0.1, 0.0), 2),
            (101, Point::new(0.5, 0.2, 0.0), 5),
        ] {
            combined.edges.push([parent, combined.nodes.len()]);
            combined.nodes.push(p);
            combined.ids.push(id);
        }
        assert_eq!(addition(&combined, &base, None), Addition::Kept(1));
        // Farther back, the later frame added two ends: this frame's one
        // waits for a frame that adds both.
        assert_eq!(addition(&combined, &base, Some(2)), Addition::Dropped);
        assert_eq!(addition(&combined, &base, Some(1)), Addition::Kept(1));
        let undone = |breaks: bool, frames: usize| {
            let mut finals = vec![combined.clone(); MIN_ADDED_FRAMES + 1];
            let run = AddedRun {
                breaks,
                frames: (0..frames).map(|i| (i, base.clone())).collect(),
            };
            run.undo_if_brief(&mut finals);
            finals.iter().filter(|s| s.len() == base.len()).count()
        };
        // Too brief, and it changes the topology: undone.
        assert_eq!(undone(true, MIN_ADDED_FRAMES - 1), MIN_ADDED_FRAMES - 1);
        // Long enough, or continuing the later topology: kept.
        assert_eq!(undone(true, MIN_ADDED_FRAMES), 0);
        assert_eq!(undone(false, 1), 0);
    }
}
