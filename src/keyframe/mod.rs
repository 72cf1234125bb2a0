//! Key-frame skeletons: the complete curve skeleton of one raw point cloud.
//!
//! The paper takes its key-frame skeletons from Huang et al. 2013's
//! L1-medial contraction (kept for comparison in
//! [`crate::compare::contraction`]), whose samples stall on thick parts and
//! junctions. This extractor takes the branches from the surface's own
//! structure and the geometry from its cross-sections (docs/departures.md):
//!
//! 1. **Level sets** ([`reeb_graph`]): a k-nearest-neighbour graph of the
//!    points ([`crate::geometry::neighbour_graph::NeighbourGraph`]: gaps wider than the sampling are not
//!    linked, outliers stay alone, pieces smaller than `p.min_piece` are
//!    dropped); on each piece the graph distance from a far point (end of
//!    a double sweep); bands `p.band` wide; every connected piece of a band
//!    a node at its centroid ([`crate::geometry::level_sets::LevelSets`]). On a tube these pieces are
//!    rings and the nodes follow the axis; the graph is a discrete Reeb
//!    graph, a tree unless the shape has a handle.
//! 2. **Graph** (`reeb_graph::Surface::level_set_graph`): the spanning forest that
//!    keeps the strongest contacts between pieces (a touch between two
//!    parts is where a false cycle is cut), plus the cycles that go round
//!    a hole (a probe of the cycle in the opening it spans:
//!    [`crate::keyframe::bridge::hole_probes`]); links through the contact
//!    between two pieces; the surface's pieces (a scan's) joined by their
//!    shortest links.
//! 3. **Junctions** (`cleanup::junctions_deepened`): a fork of the level sets lies
//!    where parts separate, on the surface; it climbs the distance to the
//!    surface into the middle of the thick part, the branches follow
//!    (straight where that stays inside, along its way where not), and
//!    forks a short branch joins are merged.
//! 4. **Clean-up**: bumps and parallel spurs pruned
//!    ([`crate::geometry::graph_ops::prune_bumps`]), resampled, smoothed.
//! 5. **Centring** ([`crate::keyframe::recentre`]): every chain node moves to the centre
//!    of a circle fitted to the surface's planar cross-section through it
//!    (a slab perpendicular to the chain, the connected piece round the
//!    node), which also centres a scan's half rings; short branches that
//!    no section closes round and that end inside the body (a scan's half
//!    shells and rims) are pruned (`cleanup::uncentred_spurs_pruned`,
//!    [`KeyframeParams::min_centred`]); a limb's axis is
//!    carried on into the junction it meets (`cleanup::limbs_extended`: through
//!    the hip joint up to the pelvis's height, then in); a limb whose
//!    branch runs on past its root to a fork behind it (an arm hanging
//!    beside the torso, joined below the shoulder) is attached at its root
//!    instead (`cleanup::limbs_rerooted`); tips are drawn back from the surface to
//!    the centre of their end caps.
//!
//! A closed body's skeleton is the solid's ([`solid_skeleton`]: the
//! [`SOLID_STEPS`]), drawn again on the solid parted at the slits where
//! two parts touch when a branch crosses one ([`contact`]). An open one (a single-view scan) gets the level sets
//! above, or, as an experiment ([`keyframe_skeleton_seen`]), the skeleton
//! of the solid behind its visible side ([`seen_solid`],
//! [`seen_solid_skeleton`]).
//!
//! Everything is relative to the bounding-box diagonal and the sampling
//! spacing, so a scaled cloud gives the scaled skeleton, and no step is
//! random: the skeleton does not depend on a seed, and is the same whatever
//! the thread count. The clean-up after the level-set graph is the named,
//! ordered list [`LEVEL_SET_STEPS`]; [`level_set_skeleton`] shows the graph
//! after each step to a debug tool.

pub mod bridge;
pub mod cleanup;
pub mod contact;
pub mod recentre;
pub mod reeb_graph;
pub mod seen_solid;
pub mod solid;
pub mod teasar;
pub mod thin_parts;
pub mod zip;

use crate::geometry::kdtree::PointTree;
use crate::geometry::neighbour_graph::NeighbourGraph;
use crate::keyframe::cleanup::{
    junctions_deepened, limbs_extended, limbs_rerooted, pruned, tips_drawn_in, tips_trimmed,
    uncentred_spurs_pruned,
};
use crate::keyframe::reeb_graph::Surface;
use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// Parameters of the level-set key-frame skeleton. Lengths are fractions
/// of the bounding-box diagonal; one set serves every body.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KeyframeParams {
    /// Endpoint branches shorter than this beyond the depth of their
    /// junction are pruned.
    pub spur: f64,
    /// Node spacing of the output.
    pub spacing: f64,
    /// Shortest loop kept.
    pub min_cycle: f64,
    /// Width of the level-set bands. Narrower bands break into more pieces
    /// (more spurs and cycles to clean); wider ones blur forks.
    pub band: f64,
    /// Neighbours of a point in the surface graph.
    pub neighbours: usize,
    /// Longest surface-graph link, in sampling spacings (the median
    /// distance to the `neighbours`-th neighbour).
    pub link: f64,
    /// Smallest piece of surface skeletonized, as a fraction of the points:
    /// smaller pieces are outliers.
    pub min_piece: f64,
    /// Rounds of moving the chain nodes to the centres of the surface's
    /// cross-sections.
    pub recentre: usize,
    /// A short endpoint branch (at most [`cleanup::SPUR_MAX_LENGTH`]) whose
    /// chain nodes were centred on a section of their own less often than
    /// this fraction in the last centring round is pruned, unless its tip
    /// lies on the surface (within [`cleanup::SPUR_TIP_DEPTH`]): a branch
    /// no section closes round, ending inside a thick part — on a
    /// single-view scan, the level sets of a torso's or mantle's half shell
    /// and its rims (0 keeps them, as does `recentre` 0, which centres
    /// nothing). Beyond the paper.
    pub min_centred: f64,
    /// Junctions joined by a branch shorter than this many times their
    /// depth are merged (0 turns junction placement off).
    pub junction_merge: f64,
    /// Whether branches that leave a junction side by side are zipped
    /// ([`SolidStep::Zipped`]; default true). Beyond the paper.
    pub zip: bool,
    /// A part of the surface the solid's skeleton does not reach is grafted
    /// on from the level sets when it reaches at least `spur` from where
    /// it joins and is at least this many times as long as it lies deep
    /// ([`thin_parts`]: a tail against a thigh or along the rump; 0 grafts
    /// none, and the level sets are not drawn). Beyond the paper.
    pub thin_parts: f64,
    /// How a closed frame is made a solid ([`solid::SolidParams`]).
    pub solid: solid::SolidParams,
    /// Which parts of the solid become branches ([`teasar::TeasarParams`]).
    pub teasar: teasar::TeasarParams,
}

impl Default for KeyframeParams {
    fn default() -> Self {
        KeyframeParams {
            spur: 0.04,
            spacing: 0.012,
            min_cycle: 0.15,
            band: 0.03,
            neighbours: 10,
            link: 1.5,
            min_piece: 0.005,
            recentre: 3,
            min_centred: 0.2,
            junction_merge: 1.5,
            zip: true,
            thin_parts: 15.0,
            solid: solid::SolidParams::default(),
            teasar: teasar::TeasarParams::default(),
        }
    }
}

/// The key-frame skeleton of `points` (see the module documentation): the
/// solid's skeleton where the surface closes round a body
/// ([`solid_skeleton`]), the level-set skeleton where it does not (a
/// single-view scan). Deterministic whatever the thread count; node ids
/// are `0..n`.
pub fn keyframe_skeleton(points: &[Point], p: &KeyframeParams) -> Skeleton {
    solid_skeleton(points, p, &mut |_, _| {})
        .unwrap_or_else(|| level_set_skeleton(points, p, &mut |_, _| {}))
}

/// As [`keyframe_skeleton`], but a frame whose surface does not close gets
/// the skeleton of the solid behind its visible side
/// ([`seen_solid_skeleton`]), the level sets only where that has no
/// extent. Not the default: on the real scans it runs inside the body
/// where the level sets tangle, but it recalls less of what the scan shows
/// (docs/results.md).
pub fn keyframe_skeleton_seen(points: &[Point], p: &KeyframeParams) -> Skeleton {
    let solid = (points.len() >= MIN_SOLID_POINTS).then(|| {
        let tree = crate::geometry::kdtree::PointTree::new(points);
        closed_solid_skeleton(points, &tree, p, &mut |_, _| {})
            .or_else(|| behind_seen_skeleton(points, &tree, p, &mut |_, _| {}))
    });
    solid
        .flatten()
        .unwrap_or_else(|| level_set_skeleton(points, p, &mut |_, _| {}))
}

/// The steps of the solid's skeleton, in the order of [`SOLID_STEPS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolidStep {
    /// The solid's medial paths from every part that reaches out farther
    /// than the body is thick there towards its deepest voxel, and from
    /// where they enter the part the tree covers to the nearest point of
    /// the tree ([`teasar::medial_tree`]).
    Thinned,
    /// The tree's loops closed where the solid goes round a hole: a tip
    /// that ends against a far part of the tree is joined to it when the
    /// cycle that makes goes round a hole of the shape (a hand on a hip),
    /// not where two parts merely touch.
    LoopsClosed,
    /// Endpoint branches that do not reach `spur` beyond the depth of
    /// their junction, along the branch or in a straight line, pruned:
    /// bumps and the outer corners of bent limbs, not limbs
    /// ([`crate::geometry::graph_ops::prune_bumps`]).
    SpursPruned,
    /// Junctions joined by a branch shorter than `junction_merge` times
    /// their depth merged, no group wider than that
    /// ([`crate::geometry::graph_ops::merge_junctions`]): the forks of arms
    /// that meet one thick part a little apart (an octopus's head) are one,
    /// so their count does not change from key to key.
    JunctionsMerged,
    /// Resampled to nodes `spacing` apart and smoothed.
    Smoothed,
    /// Branches that leave a junction side by side inside one part zipped
    /// into one, their fork moved to where they part ([`zip::zipped`],
    /// [`KeyframeParams::zip`]): a thick torso's star of rays becomes a
    /// spine with limbs.
    Zipped,
    /// Chain nodes moved to the centres of the surface's cross-sections,
    /// `recentre` rounds (the voxels place them only to a voxel).
    Centred,
    /// Short endpoint branches that no cross-section closes round and that
    /// end inside the body pruned, as on the level sets
    /// (`cleanup::uncentred_spurs_pruned`, `min_centred`): a branch that
    /// runs across a flat part (a tentacle's web, an arm fused to the
    /// torso) is cut by every section along the part, a limb's are closed
    /// round it.
    UncentredPruned,
    /// The thin parts the solid welds to what they touch or is too coarse
    /// to hold (a tail against a thigh or along the rump) grafted on from
    /// the surface's level sets ([`thin_parts`],
    /// [`KeyframeParams::thin_parts`]), which a closed frame draws beside
    /// the solid's first steps.
    ThinPartsGrafted,
    /// Every limb's tip drawn back onto its axis to the centre of its end
    /// cap (`cleanup::tips_drawn_in`), where the tracking ends limbs: the
    /// solid's farthest voxels lie in its thickened shell, outside the
    /// points.
    TipsDrawnIn,
}

impl SolidStep {
    /// The step's name, for debug tools.
    pub fn name(self) -> &'static str {
        match self {
            SolidStep::Thinned => "thinned",
            SolidStep::LoopsClosed => "loops_closed",
            SolidStep::SpursPruned => "spurs_pruned",
            SolidStep::JunctionsMerged => "junctions_merged",
            SolidStep::Smoothed => "smoothed",
            SolidStep::Zipped => "zipped",
            SolidStep::Centred => "centred",
            SolidStep::UncentredPruned => "uncentred_pruned",
            SolidStep::ThinPartsGrafted => "thin_parts_grafted",
            SolidStep::TipsDrawnIn => "final",
        }
    }
}

/// The solid's skeleton, step by step.
pub const SOLID_STEPS: [SolidStep; 10] = [
    SolidStep::Thinned,
    SolidStep::LoopsClosed,
    SolidStep::SpursPruned,
    SolidStep::JunctionsMerged,
    SolidStep::Smoothed,
    SolidStep::Zipped,
    SolidStep::Centred,
    SolidStep::UncentredPruned,
    SolidStep::ThinPartsGrafted,
    SolidStep::TipsDrawnIn,
];

/// The skeleton of the solid behind a single-view surface, step by step:
/// the solid's steps but the centring, whose cross-sections of a half
/// shell are arcs round the visible side, not rings round the part (the
/// solid's own voxels already place the axis at the middle of its depth).
pub const SEEN_SOLID_STEPS: [SolidStep; 5] = [
    SolidStep::Thinned,
    SolidStep::LoopsClosed,
    SolidStep::SpursPruned,
    SolidStep::JunctionsMerged,
    SolidStep::Smoothed,
];

/// A tip ends against another part of the tree when a node of it lies
/// within this many times the depth of the tip's part (plus a voxel): the
/// two sides of a cut loop end a part's width or two apart.
const TOUCH_DEPTHS: f64 = 4.0;

/// Two parts are one where the solid between them is at least this share of
/// the tip part's depth deep all the way: fused (a hand on a hip), not
/// touching (a hand against a knee, a limb against another).
const FUSED_DEPTH: f64 = 0.5;

/// Voxels beyond a branch's covering ball ([`teasar::TeasarParams::scale`])
/// within which a tip still ends against it: the ball is drawn round voxel
/// centres.
const COVER_SLACK: f64 = 2.0;

/// A node is on another part than the tip when the way to it along the
/// tree is at least this many times the straight gap: a bent limb's own
/// nodes come near its tip, but the way round to them is short.
const LOOP_DETOUR: f64 = 4.0;

/// Probes of a cycle ([`crate::keyframe::bridge::hole_probes`]: its
/// centroid and the midpoints of its chords) that must fall in the opening
/// the cycle spans for a loop to be closed: a hole the cycle goes round
/// holds several, the slit between a hanging arm and the torso its hand
/// touches one, a web between two tentacles none.
const HOLE_PROBES: usize = 2;

/// Nodes from a tip along its branch over which the part's depth is taken.
const TIP_DEPTH_STEPS: usize = 8;

/// `s` (a tree, with `depth` by node id) with the loops the shape has: each
/// tip joined to the nearest node of another part of the tree that it
/// touches ([`TOUCH_DEPTHS`], or where the balls the two branches covered
/// meet: [`COVER_SLACK`]; the way round to it [`LOOP_DETOUR`] times the
/// gap) and is fused to ([`FUSED_DEPTH`]: two limbs that only come near or
/// touch each other are not), where the cycle that closes is longer than
/// `min_cycle` and goes round a hole of the points (`tree`;
/// [`HOLE_PROBES`] of [`crate::keyframe::bridge::hole_probes`]).
fn loops_closed(
    s: &Skeleton,
    depth: &[f64],
    tree: &crate::geometry::kdtree::PointTree,
    body: &solid::Solid,
    diag: f64,
    p: &KeyframeParams,
) -> Skeleton {
    let h = body.grid.h;
    let mut out = s.clone();
    let nodes = crate::geometry::kdtree::PointTree::new(&s.nodes);
    let deg = s.degrees();
    let widest_cover = depth.iter().copied().fold(0.0, f64::max) * p.teasar.scale
        + p.teasar.margin * diag
        + COVER_SLACK * h;
    // The graph so far: a loop closed from one side is not closed again from
    // the other.
    let mut adj = s.adjacency();
    for tip in (0..s.len()).filter(|&k| deg[k] == 1) {
        // The part's depth a little way in (the tip itself is on the
        // surface).
        let (mut prev, mut cur, mut thick) = (tip, tip, 0.0f64);
        for _ in 0..TIP_DEPTH_STEPS {
            thick = thick.max(depth[s.ids[cur] as usize]);
            let Some(&next) = adj[cur].iter().find(|&&n| n != prev) else {
                break;
            };
            (prev, cur) = (cur, next);
        }
        // Against a part: within a few of its own depths of it, or where
        // the balls the two branches covered meet (the tree's growth
        // stopped this tip's branch there).
        let reach = TOUCH_DEPTHS * thick + h;
        let covered = |d: f64| p.teasar.scale * d + p.teasar.margin * diag + COVER_SLACK * h;
        let own = covered(thick);
        let mut near = Vec::new();
        nodes.within(&s.nodes[tip], reach.max(own + widest_cover), |k, d2| {
            if d2 <= reach * reach || d2 <= (own + covered(depth[s.ids[k] as usize])).powi(2) {
                near.push((d2, k))
            }
        });
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (d2, k) in near {
            let Some(path) =
                crate::geometry::graph_ops::shortest_path(&s.nodes, &adj, tip, k, f64::INFINITY)
            else {
                continue;
            };
            let length = s.path_length(&path);
            // From inside the tip's part (the tip is on the surface).
            let bridge = body.shallowest_on_segment(&s.nodes[cur], &s.nodes[k]);
            let gap = d2.sqrt();
            if length <= p.min_cycle * diag
                || length < LOOP_DETOUR * gap
                || bridge < FUSED_DEPTH * thick
            {
                continue;
            }
            let cycle: Vec<Point> = path.iter().map(|&i| s.nodes[i]).collect();
            // A hole, not the slit between two parts that touch: more
            // than one of the cycle's probes falls in it.
            if crate::keyframe::bridge::hole_probes(&cycle, tree, h, 0.3 * diag) >= HOLE_PROBES {
                out.edges.push([tip, k]);
                adj[tip].push(k);
                adj[k].push(tip);
            }
            break;
        }
    }
    out
}

/// Most rounds of spur pruning (each takes at most one spur a junction).
const MAX_PRUNE_ROUNDS: usize = 1000;

/// The skeleton of the solid `points` enclose, by the [`SOLID_STEPS`]; `None`
/// where the surface does not close ([`solid::Solid::closed`]).
/// `observe(step name, skeleton)` sees it after every step.
pub fn solid_skeleton(
    points: &[Point],
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Option<Skeleton> {
    if points.len() < MIN_SOLID_POINTS {
        return None;
    }
    let tree = crate::geometry::kdtree::PointTree::new(points);
    closed_solid_skeleton(points, &tree, p, observe)
}

/// Fewest points either solid's skeleton is drawn from.
const MIN_SOLID_POINTS: usize = 4;

/// [`solid_skeleton`] of `points` with their k-d tree `tree`: the
/// skeleton of the whole solid, or, where a branch of it runs through a
/// slit between two parts that touch ([`contact::crossed_slits`]), the
/// skeleton of the solid parted there if it has no more endpoints and
/// loops and the parting cuts off no more than [`MAX_CUT_OFF`] of the
/// solid (parting lets a branch end in its own part; a part it adds is one
/// the rig does not have, a jaw or a flap). `observe` sees the steps of
/// the skeleton taken.
fn closed_solid_skeleton(
    points: &[Point],
    tree: &crate::geometry::kdtree::PointTree,
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Option<Skeleton> {
    let body = solid::Solid::new(points, tree, &p.solid)?;
    if !body.closed {
        return None;
    }
    let diag = crate::types::frame::diagonal(points);
    // The level sets the thin parts are taken from are drawn beside the
    // solid's first steps, on another thread where there is one; each
    // skeleton is kept with the steps it went through, shown for the one
    // taken.
    let surface = FrameSurface::new(points, tree, p);
    let (s, steps) = rayon::scope(|scope| {
        if p.thin_parts > 0.0 {
            scope.spawn(|_| surface.draw_beside(p));
        }
        let draw = |body: &solid::Solid| {
            let mut steps = Vec::new();
            let s = skeleton_of_solid(
                points,
                tree,
                body,
                diag,
                p,
                &SOLID_STEPS,
                Some(&surface),
                &mut |step, s| steps.push((step.to_string(), s.clone())),
            );
            (s, steps)
        };
        let (mut s, mut steps) = draw(&body);
        if let Some(slit) = &body.slit {
            let cut = contact::crossed_slits(&body.grid, slit, &s);
            if cut.contains(&true) {
                let parted = body.without(&cut);
                let solid = parted.inside.iter().filter(|&&i| i).count();
                let cut_off = contact::left_out(&parted).saturating_sub(contact::left_out(&body));
                let (t, parted_steps) = draw(&parted);
                let (a, b) = (s.topology(), t.topology());
                if b.endpoints <= a.endpoints
                    && b.loops <= a.loops
                    && cut_off as f64 <= MAX_CUT_OFF * solid as f64
                {
                    (s, steps) = (t, parted_steps);
                }
            }
        }
        (s, steps)
    });
    for (step, g) in &steps {
        observe(step, g);
    }
    Some(s)
}

/// Largest share of a parted solid that the parting may cut off from the
/// piece its skeleton is drawn on (crumbs of a slit's rim, not a part).
const MAX_CUT_OFF: f64 = 0.005;

/// The skeleton of the solid behind a surface seen from one side (a
/// single-view scan; [`seen_solid`]), by the [`SEEN_SOLID_STEPS`], in the
/// frame of `points`; `None` for a cloud without extent.
pub fn seen_solid_skeleton(
    points: &[Point],
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Option<Skeleton> {
    if points.len() < MIN_SOLID_POINTS {
        return None;
    }
    let tree = crate::geometry::kdtree::PointTree::new(points);
    behind_seen_skeleton(points, &tree, p, observe)
}

/// [`seen_solid_skeleton`] of `points` with their k-d tree `tree`.
fn behind_seen_skeleton(
    points: &[Point],
    tree: &crate::geometry::kdtree::PointTree,
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Option<Skeleton> {
    let view = seen_solid::view_direction(points, tree)?;
    // Seen from +z: the camera up the z axis (a view straight down −z has
    // no shortest turn onto it; half a turn about x does).
    let turn = nalgebra::Rotation3::rotation_between(&view, &crate::types::Vector::z())
        .unwrap_or_else(|| {
            nalgebra::Rotation3::from_axis_angle(
                &crate::types::Vector::x_axis(),
                std::f64::consts::PI,
            )
        });
    let turned: Vec<Point> = points.iter().map(|q| turn * q).collect();
    let turned_tree = crate::geometry::kdtree::PointTree::new(&turned);
    let body = seen_solid::solid_behind(&turned, &turned_tree, &p.solid)?;
    let back = turn.inverse();
    let mut observe_back = |step: &str, s: &Skeleton| {
        let mut t = s.clone();
        t.nodes.iter_mut().for_each(|n| *n = back * *n);
        observe(step, &t);
    };
    // Lengths relative to the frame's own diagonal, as the rest of the
    // pipeline takes them (a turned box has another).
    let diag = crate::types::frame::diagonal(points);
    let mut s = skeleton_of_solid(
        &turned,
        &turned_tree,
        &body,
        diag,
        p,
        &SEEN_SOLID_STEPS,
        None,
        &mut observe_back,
    );
    s.nodes.iter_mut().for_each(|n| *n = back * *n);
    Some(s)
}

/// What the steps of a frame's every drawing share of its surface: the
/// neighbour graph the centring cuts sections along, built once before
/// the drawings start (so that none waits inside another's build), and the
/// level-set skeleton on the same graph, drawn once: by a task beside the
/// solid's steps, or by the step that needs it if that comes first.
struct FrameSurface<'a> {
    points: &'a [Point],
    tree: &'a PointTree,
    graph: NeighbourGraph,
    /// Whether a drawing of the level sets has started.
    claimed: std::sync::atomic::AtomicBool,
    level_sets: std::sync::OnceLock<Skeleton>,
}

impl<'a> FrameSurface<'a> {
    /// The surface of `points` (with their tree), its graph built with
    /// `p.neighbours` and `p.link`.
    fn new(points: &'a [Point], tree: &'a PointTree, p: &KeyframeParams) -> Self {
        FrameSurface {
            points,
            tree,
            graph: NeighbourGraph::new(points, tree, p.neighbours, p.link),
            claimed: Default::default(),
            level_sets: Default::default(),
        }
    }

    /// Draws the level sets if no one has started to (the task beside the
    /// steps): a task that runs only after the step has claimed them must
    /// not wait for them, as it may run inside that very drawing's wait
    /// for its own work.
    fn draw_beside(&self, p: &KeyframeParams) {
        if !self.claimed.swap(true, std::sync::atomic::Ordering::AcqRel) {
            self.level_sets.get_or_init(|| self.draw(p));
        }
    }

    /// The level-set skeleton, drawn here unless the task beside has
    /// started it (then it is done, or running on another thread).
    fn level_sets(&self, p: &KeyframeParams) -> &Skeleton {
        self.claimed
            .store(true, std::sync::atomic::Ordering::Release);
        self.level_sets.get_or_init(|| self.draw(p))
    }

    fn draw(&self, p: &KeyframeParams) -> Skeleton {
        level_set_skeleton_on(self.points, self.tree, &self.graph, p, &mut |_, _| {})
    }
}

/// The skeleton of the solid `body` of `points` by `steps` (each of
/// [`SolidStep`] reads its own settings of `p`; its lengths are fractions
/// of `diag`). `surface` is that of `points`, shared by every drawing of
/// the same frame; without it (the solid behind a single-view scan, whose
/// sections are arcs) the steps that cut the surface, [`SolidStep::Centred`]
/// and [`SolidStep::ThinPartsGrafted`], are left out.
#[allow(clippy::too_many_arguments)]
fn skeleton_of_solid(
    points: &[Point],
    tree: &crate::geometry::kdtree::PointTree,
    body: &solid::Solid,
    diag: f64,
    p: &KeyframeParams,
    steps: &[SolidStep],
    surface: Option<&FrameSurface>,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Skeleton {
    let mut s = Skeleton::default();
    let mut depth: Vec<f64> = Vec::new();
    let mut centred: Vec<bool> = Vec::new();
    for &step in steps {
        match step {
            SolidStep::Thinned => {
                (s, depth) =
                    teasar::medial_tree(&body.grid, &body.inside, &body.depth, diag, &p.teasar);
            }
            SolidStep::LoopsClosed => {
                s = loops_closed(&s, &depth, tree, body, diag, p);
            }
            SolidStep::SpursPruned => {
                for _ in 0..MAX_PRUNE_ROUNDS {
                    let next = crate::geometry::graph_ops::prune_bumps(&s, p.spur * diag, |k| {
                        depth[s.ids[k] as usize]
                    });
                    if next.len() == s.len() {
                        break;
                    }
                    s = next;
                }
            }
            SolidStep::JunctionsMerged if p.junction_merge > 0.0 => {
                let d: Vec<f64> = s.ids.iter().map(|&id| depth[id as usize]).collect();
                s = crate::geometry::graph_ops::merge_junctions(&s, &d, p.junction_merge);
            }
            SolidStep::JunctionsMerged => {}
            SolidStep::Smoothed => {
                s = crate::geometry::graph_ops::resample(&s, p.spacing * diag);
                s = crate::geometry::graph_ops::smooth(&s, SMOOTHING_LAMBDA, SMOOTHING_STEPS);
                s.ids = (0..s.len() as u64).collect();
            }
            SolidStep::Zipped if p.zip => s = zip::zipped(&s, &|x| tree.depth(x)),
            SolidStep::Zipped => {}
            SolidStep::Centred => {
                let Some(surface) = surface else { continue };
                let sections = crate::keyframe::recentre::CrossSections {
                    points,
                    tree,
                    graph: &surface.graph,
                    diag,
                };
                for _ in 0..p.recentre {
                    (s, centred) =
                        crate::keyframe::recentre::recentre(&s, &sections, &Default::default());
                    s = crate::geometry::graph_ops::smooth(
                        &s,
                        SMOOTHING_LAMBDA,
                        RECENTRE_SMOOTHING_STEPS,
                    );
                }
            }
            SolidStep::UncentredPruned if p.recentre > 0 && p.min_centred > 0.0 => {
                let depth = |x: &Point| tree.depth(x);
                (s, _) = uncentred_spurs_pruned(&s, &centred, &depth, diag, p.min_centred);
                s.ids = (0..s.len() as u64).collect();
            }
            SolidStep::UncentredPruned => {}
            SolidStep::ThinPartsGrafted if p.thin_parts > 0.0 => {
                let Some(surface) = surface else { continue };
                s = thin_parts::thin_parts_grafted(
                    &s,
                    points,
                    tree,
                    p.spur * diag,
                    p.thin_parts,
                    || surface.level_sets(p).clone(),
                );
            }
            SolidStep::ThinPartsGrafted => {}
            SolidStep::TipsDrawnIn => s = tips_drawn_in(&s, points, tree),
        }
        observe(step.name(), &s);
    }
    s
}

/// The level-set skeleton of `points`; `observe(stage, graph)` sees the
/// graph after every stage (`raw`, `deepened`, `merged`, `pruned`,
/// `centred`, `final`), for pictures and debugging.
pub fn level_set_skeleton(
    points: &[Point],
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Skeleton {
    if points.len() < 4 || crate::types::frame::diagonal(points) <= 0.0 {
        return Skeleton::default();
    }
    let tree = PointTree::new(points);
    let graph = NeighbourGraph::new(points, &tree, p.neighbours, p.link);
    level_set_skeleton_on(points, &tree, &graph, p, observe)
}

/// [`level_set_skeleton`] of `points` with their tree and neighbour graph
/// (`p.neighbours`, `p.link`): at least 4 points with extent, which its
/// callers have checked ([`level_set_skeleton`], and a closed solid's
/// [`FrameSurface`]).
fn level_set_skeleton_on(
    points: &[Point],
    tree: &PointTree,
    graph: &NeighbourGraph,
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Skeleton {
    let surface = Surface::new(points, tree, graph, p);
    let raw = surface.level_set_graph(p);
    finish_level_sets(&raw, &surface, p, observe)
}

/// The steps that make the level-set graph a skeleton, in the order of
/// [`LEVEL_SET_STEPS`]; each reads its own settings of [`KeyframeParams`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CleanupStep {
    /// Junctions moved from the surface into the thick parts they sit in
    /// (`junctions_deepened`; off when `junction_merge` is 0).
    JunctionsDeepened,
    /// Junctions joined by a branch shorter than `junction_merge` times
    /// their depth merged ([`crate::geometry::graph_ops::merge_junctions`]).
    JunctionsMerged,
    /// Bumps and parallel spurs shorter than `spur` beyond their
    /// junction's depth pruned ([`crate::geometry::graph_ops::prune_bumps`]).
    BumpsPruned,
    /// Resampled to nodes `spacing` apart and smoothed ([`SMOOTHING_STEPS`]).
    Resampled,
    /// Chain nodes moved to the centres of the surface's cross-sections,
    /// `recentre` rounds, each with [`RECENTRE_SMOOTHING_STEPS`].
    Centred,
    /// Short branches no section closes round and that end inside the body
    /// pruned (`uncentred_spurs_pruned`, `min_centred`).
    UncentredPruned,
    /// Each limb's axis carried on into the junction it meets
    /// (`limbs_extended`).
    LimbsExtended,
    /// A limb whose branch runs past its root to a fork behind it attached
    /// at its root (`limbs_rerooted`).
    LimbsRerooted,
    /// [`CleanupStep::BumpsPruned`] again, on the final geometry.
    BumpsPrunedAgain,
    /// Every tip drawn back from the surface to the centre of its end cap
    /// (`tips_trimmed`, at most [`TIP_TRIM_SPURS`] × `spur`).
    TipsTrimmed,
}

impl CleanupStep {
    /// The step's name, for debug tools.
    pub fn name(self) -> &'static str {
        match self {
            CleanupStep::JunctionsDeepened => "deepened",
            CleanupStep::JunctionsMerged => "merged",
            CleanupStep::BumpsPruned => "pruned",
            CleanupStep::Resampled => "resampled",
            CleanupStep::Centred => "centred",
            CleanupStep::UncentredPruned => "uncentred_pruned",
            CleanupStep::LimbsExtended => "limbs_extended",
            CleanupStep::LimbsRerooted => "limbs_rerooted",
            CleanupStep::BumpsPrunedAgain => "pruned_again",
            CleanupStep::TipsTrimmed => "final",
        }
    }
}

/// The level-set graph's clean-up, in order.
pub const LEVEL_SET_STEPS: [CleanupStep; 10] = [
    CleanupStep::JunctionsDeepened,
    CleanupStep::JunctionsMerged,
    CleanupStep::BumpsPruned,
    CleanupStep::Resampled,
    CleanupStep::Centred,
    CleanupStep::UncentredPruned,
    CleanupStep::LimbsExtended,
    CleanupStep::LimbsRerooted,
    CleanupStep::BumpsPrunedAgain,
    CleanupStep::TipsTrimmed,
];

/// λ of the Laplacian smoothing of chain nodes in the clean-up.
pub const SMOOTHING_LAMBDA: f64 = 0.5;
/// Laplacian steps after resampling: enough to take out the zig-zag of
/// the links between level-set pieces.
pub const SMOOTHING_STEPS: usize = 10;
/// Laplacian steps after each centring round: a light touch that keeps
/// the centres.
pub const RECENTRE_SMOOTHING_STEPS: usize = 2;
/// How far a tip may be drawn back, in `spur` lengths.
pub const TIP_TRIM_SPURS: f64 = 2.0;
/// The level-set skeleton's centring leaves a node in place whose section
/// is more than this many times as wide as its neighbours'
/// ([`crate::keyframe::recentre::RecentreParams::radius_outlier`]): the
/// level sets serve the surfaces that do not close, and on a single-view
/// scan the nearly flat side of a thick torso fits circles of almost any
/// size, whose centres drew spikes far behind the shell. Closed frames
/// (the solid's skeleton) and the tracking between key frames centre
/// without this test.
pub const LEVEL_SET_RADIUS_OUTLIER: f64 = 2.0;

/// The level-set graph `raw` made a skeleton by the [`LEVEL_SET_STEPS`];
/// `observe(step name, skeleton)` sees it before the first (`raw`) and
/// after every step.
fn finish_level_sets(
    raw: &Skeleton,
    surface: &Surface,
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Skeleton {
    let diag = surface.diag;
    let mut s = raw.clone();
    // Per node: whether its last centring found a section of its own.
    let mut centred = vec![false; s.len()];
    observe("raw", &s);
    for step in LEVEL_SET_STEPS {
        s = match step {
            CleanupStep::JunctionsDeepened if p.junction_merge > 0.0 => {
                junctions_deepened(&s, surface, p.band * diag)
            }
            CleanupStep::JunctionsMerged if p.junction_merge > 0.0 => {
                let depth: Vec<f64> = s.nodes.iter().map(|x| surface.depth(x)).collect();
                crate::geometry::graph_ops::merge_junctions(&s, &depth, p.junction_merge)
            }
            CleanupStep::JunctionsDeepened | CleanupStep::JunctionsMerged => continue,
            CleanupStep::BumpsPruned | CleanupStep::BumpsPrunedAgain => pruned(&s, surface, p),
            CleanupStep::Resampled => {
                let r = crate::geometry::graph_ops::resample(&s, p.spacing * diag);
                let r = crate::geometry::graph_ops::smooth(&r, SMOOTHING_LAMBDA, SMOOTHING_STEPS);
                centred = vec![false; r.len()];
                r
            }
            CleanupStep::Centred => {
                for _ in 0..p.recentre {
                    (s, centred) = crate::keyframe::recentre::recentre(
                        &s,
                        &surface.cross_sections(),
                        &crate::keyframe::recentre::RecentreParams {
                            radius_outlier: LEVEL_SET_RADIUS_OUTLIER,
                            ..Default::default()
                        },
                    );
                    s = crate::geometry::graph_ops::smooth(
                        &s,
                        SMOOTHING_LAMBDA,
                        RECENTRE_SMOOTHING_STEPS,
                    );
                }
                s
            }
            CleanupStep::UncentredPruned if p.recentre > 0 && p.min_centred > 0.0 => {
                let depth = |x: &Point| surface.depth(x);
                let out;
                (out, centred) = uncentred_spurs_pruned(&s, &centred, &depth, diag, p.min_centred);
                out
            }
            CleanupStep::UncentredPruned => continue,
            CleanupStep::LimbsExtended => limbs_extended(&s, &centred, surface),
            CleanupStep::LimbsRerooted => limbs_rerooted(&s, surface),
            CleanupStep::TipsTrimmed => {
                let mut t = tips_trimmed(&s, surface, TIP_TRIM_SPURS * p.spur * diag);
                t.ids = (0..t.len() as u64).collect();
                t
            }
        };
        observe(step.name(), &s);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::lab::test_shapes::cylinder;

    #[test]
    fn cylinder_is_one_chain_on_the_axis() {
        let s = keyframe_skeleton(&cylinder(8000), &KeyframeParams::default());
        let t = s.topology();
        assert_eq!(
            (t.components, t.loops, t.endpoints, t.junctions),
            (1, 0, 2, 0),
            "{t:?}"
        );
        // The tube is open at x = ±1; away from those rims it is on the axis.
        for n in s.nodes.iter().filter(|n| n.x.abs() < 0.9) {
            assert!(n.y.hypot(n.z) < 0.02, "off axis: {n}");
        }
        assert!(s.length() > 1.6, "{}", s.length());
    }

    /// Points every `step` on the surface of the box `lo..hi`.
    fn box_surface(lo: Point, hi: Point, step: f64) -> Vec<Point> {
        let n = |a: usize| (((hi[a] - lo[a]) / step).ceil() as usize).max(1);
        let at = |a: usize, k: usize| lo[a] + (hi[a] - lo[a]) * k as f64 / n(a) as f64;
        let mut pts = Vec::new();
        for i in 0..=n(0) {
            for j in 0..=n(1) {
                for k in 0..=n(2) {
                    let on = [
                        i == 0 || i == n(0),
                        j == 0 || j == n(1),
                        k == 0 || k == n(2),
                    ];
                    if on.iter().any(|&b| b) {
                        pts.push(Point::new(at(0, i), at(1, j), at(2, k)));
                    }
                }
            }
        }
        pts
    }

    #[test]
    fn a_solid_loses_the_branches_no_section_closes_round_and_keeps_its_limbs() {
        // A square torso with limbs to ±x, and a flat fin along the +x
        // limb: the block of limb and fin gives a short branch inside it.
        let step = 0.01;
        let mut pts = box_surface(
            Point::new(-0.2, -0.2, -0.2),
            Point::new(0.2, 0.2, 0.2),
            step,
        );
        pts.extend(box_surface(
            Point::new(0.2, -0.05, -0.05),
            Point::new(0.8, 0.05, 0.05),
            step,
        ));
        pts.extend(box_surface(
            Point::new(-0.8, -0.05, -0.05),
            Point::new(-0.2, 0.05, 0.05),
            step,
        ));
        pts.extend(box_surface(
            Point::new(0.3, 0.05, -0.03),
            Point::new(0.8, 0.25, 0.03),
            step,
        ));
        let diag = crate::types::frame::diagonal(&pts);
        let tree = crate::geometry::kdtree::PointTree::new(&pts);
        let ends = |s: &Skeleton| -> Vec<Point> {
            let d = s.degrees();
            (0..s.len())
                .filter(|&k| d[k] == 1)
                .map(|k| s.nodes[k])
                .collect()
        };
        let mut centred = Vec::new();
        let s = solid_skeleton(&pts, &KeyframeParams::default(), &mut |step, s| {
            if step == SolidStep::Centred.name() {
                centred = ends(s);
            }
        })
        .expect("a closed body");
        let kept = ends(&s);
        let gone: Vec<&Point> = centred.iter().filter(|p| !kept.contains(p)).collect();
        assert!(!gone.is_empty(), "nothing pruned: {centred:?}");
        // What went ended inside the body, not on its surface.
        for p in gone {
            assert!(tree.depth(p) > cleanup::SPUR_TIP_DEPTH * diag, "{p}");
        }
        // The limbs stay, out to near their ends.
        assert!(kept.iter().any(|n| n.x > 0.7), "{kept:?}");
        assert!(kept.iter().any(|n| n.x < -0.7), "{kept:?}");
    }

    /// Degenerate clouds give a valid skeleton (maybe empty), no panic, from
    /// both extractors.
    #[test]
    fn degenerate_clouds_do_not_break_it() {
        let p = KeyframeParams::default();
        let line: Vec<Point> = (0..300).map(|i| Point::new(i as f64, 0.0, 0.0)).collect();
        let plane: Vec<Point> = (0..2000)
            .map(|i| Point::new((i % 50) as f64, (i / 50) as f64, 0.0))
            .collect();
        let same = vec![Point::new(1.0, 2.0, 3.0); 500];
        let few = vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 1.0, 0.0),
            Point::new(0.0, 0.0, 1.0),
            Point::new(1.0, 1.0, 1.0),
        ];
        let sphere: Vec<Point> = (0..4000)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / 4000.0;
                let a = i as f64 * 2.399_963_229_728_653;
                let r = (1.0 - z * z).sqrt();
                Point::new(r * a.cos(), r * a.sin(), z)
            })
            .collect();
        let half_sphere: Vec<Point> = sphere.iter().filter(|q| q.z > 0.0).copied().collect();
        for cloud in [
            &line,
            &plane,
            &same,
            &few,
            &sphere,
            &half_sphere,
            &Vec::new(),
        ] {
            for s in [
                keyframe_skeleton(cloud, &p),
                keyframe_skeleton_seen(cloud, &p),
            ] {
                assert!(s.validate().is_ok(), "{:?}", s.validate());
                assert!(s
                    .nodes
                    .iter()
                    .all(|n| n.coords.iter().all(|c| c.is_finite())));
            }
        }
    }
}
