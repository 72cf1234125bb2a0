//! One propagation step: a complete skeleton of one frame carried onto the
//! next (forward) or the previous one (backward).

use crate::geometry::icp::Rigid;
use crate::propagate::articulate::{branches_followed, forks_carried};
use crate::propagate::radius::{better_fitting, drawn_in};
use crate::propagate::segment::{LiveFrame, SegmentParams};
use crate::propagate::track::{track, Cloud};
use crate::register::{moved, propagate};
use crate::types::skeleton::Skeleton;
use std::collections::HashMap;

/// The parts of one propagation step, in the order they run
/// ([`PROPAGATION_STEPS`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// The skeleton moved by the frames' rigid motion (the window's ICP),
    /// where it is known.
    MovedRigidly,
    /// Each branch following the points round it from the frame the step
    /// comes from onto this one by its own rigid motion
    /// ([`branches_followed`]; [`crate::propagate::segment::PropagateParams::articulate`]).
    BranchesFollowed,
    /// The registration of §5.1–5.4 onto the frame's initial skeleton
    /// ([`propagate`]; [`crate::register::RegisterParams`]).
    Registered,
    /// Each branch's registered placement kept only where it keeps the key
    /// frame's radii no worse than the placement before the registration
    /// ([`better_fitting`]; [`crate::propagate::segment::PropagateParams::check_radii`]).
    RadiiKept,
    /// The skeleton tracked onto the frame's points by its cross-sections
    /// ([`track`]; [`crate::propagate::track::TrackParams`], the backward
    /// pass with its own rounds).
    Tracked,
    /// Each junction put where the surface round it moved, not where the
    /// tracking's sections took it ([`forks_carried`];
    /// [`crate::propagate::articulate::ArticulateParams::fork_reach`]).
    ForksCarried,
    /// Nodes left off their body part drawn back onto it
    /// ([`drawn_in`]; [`crate::propagate::segment::PropagateParams::off_body`]).
    DrawnIn,
}

impl Step {
    /// The step's name, for debug tools and logs.
    pub fn name(self) -> &'static str {
        match self {
            Step::MovedRigidly => "moved rigidly",
            Step::BranchesFollowed => "branches followed",
            Step::Registered => "registered",
            Step::RadiiKept => "radii kept",
            Step::Tracked => "tracked",
            Step::ForksCarried => "forks carried",
            Step::DrawnIn => "drawn in",
        }
    }
}

/// One propagation step, in order.
pub const PROPAGATION_STEPS: [Step; 7] = [
    Step::MovedRigidly,
    Step::BranchesFollowed,
    Step::Registered,
    Step::RadiiKept,
    Step::Tracked,
    Step::ForksCarried,
    Step::DrawnIn,
];

/// One propagation step from `prev`, a skeleton of the frame the
/// propagation comes from (the previous frame forward, the next one
/// backward), whose tracking cloud is `cloud`, onto live frame `f`: the
/// [`PROPAGATION_STEPS`] in order, with `t` that frame's rigid motion onto
/// `f` (none where it is unknown), `radii` the key frame's radii by id, and
/// `backward` for the backward pass's tracking rounds; `observe(step,
/// skeleton)` sees the skeleton after every step.
#[allow(clippy::too_many_arguments)]
pub fn step_from(
    mp: &SegmentParams,
    prev: &Skeleton,
    t: Option<Rigid>,
    cloud: Option<&Cloud>,
    f: &LiveFrame,
    backward: bool,
    radii: &HashMap<u64, f64>,
    observe: &mut dyn FnMut(Step, &Skeleton),
) -> Skeleton {
    let mut s = prev.clone();
    // The placement before the registration, which the radii check
    // compares the registered one with.
    let mut unregistered = None;
    // And the placement before the tracking, whose forks the surface
    // carries.
    let mut untracked = None;
    for step in PROPAGATION_STEPS {
        s = match step {
            Step::MovedRigidly => match t {
                Some(t) => moved(&s, &t),
                None => s,
            },
            Step::BranchesFollowed => match (cloud, &mp.propagate.articulate) {
                (Some(c), Some(ap)) => {
                    branches_followed(&s, c, &t.unwrap_or_default(), &f.cloud, f.diag, ap)
                }
                _ => s,
            },
            Step::Registered => {
                let r = propagate(
                    &s,
                    &f.skeleton,
                    f.diag,
                    &mp.register,
                    mp.seed ^ f.index as u64,
                );
                unregistered = Some(s);
                r
            }
            Step::RadiiKept => match &unregistered {
                Some(before) if mp.propagate.check_radii => {
                    better_fitting(before, &s, radii, &f.cloud)
                }
                _ => s,
            },
            Step::Tracked => {
                let mut p = mp.track;
                if backward {
                    p.rounds = p.backward_rounds;
                }
                let tracked = track(&s, &f.cloud, f.diag, &p);
                untracked = Some(s);
                tracked
            }
            Step::ForksCarried => match (cloud, &mp.propagate.articulate, &untracked) {
                (Some(c), Some(ap), Some(before)) if ap.fork_reach > 0.0 => {
                    forks_carried(before, &s, c, &t.unwrap_or_default(), &f.cloud, f.diag, ap)
                }
                _ => s,
            },
            Step::DrawnIn if mp.propagate.off_body > 0.0 => drawn_in(
                &s,
                radii,
                &f.cloud,
                f.diag,
                mp.propagate.off_body,
                mp.propagate.off_body_margin * f.diag,
            ),
            Step::DrawnIn => s,
        };
        observe(step, &s);
    }
    s
}

/// The rigid motion from frame `from` onto frame `f`, when `from` is the
/// frame `f` was aligned to.
pub(crate) fn motion_from(from: usize, f: &LiveFrame) -> Option<Rigid> {
    match f.to_prev {
        Some((prev, t)) if prev == from => Some(t.inverse()),
        _ => None,
    }
}

/// The rigid motion from `later` back onto frame `earlier`, when `later`
/// was aligned to it.
pub(crate) fn motion_to_prev(later: &LiveFrame, earlier: usize) -> Option<Rigid> {
    match later.to_prev {
        Some((prev, t)) if prev == earlier => Some(t),
        _ => None,
    }
}
