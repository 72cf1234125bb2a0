//! The shapes: joint hierarchies with a tube radius per bone, posed
//! analytically for any frame.
//!
//! Units are metres-like (a walker is about 1.8 tall). Local body frames
//! have x forward, y up, z to the body's left; a root transform places the
//! body in the world (y stays up).

use super::surface::Capsule;
use super::Shape;
use crate::types::{Point, Vector};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::f64::consts::{PI, TAU};

/// One posed rig: joint names, parent tree, bone radii, links, and the
/// joint positions and activity of one frame.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Posed {
    pub names: Vec<String>,
    /// Parent of each joint, -1 for the root.
    pub parents: Vec<i64>,
    /// Radius of the tube on the bone from the parent to this joint (0 for
    /// the root).
    pub radii: Vec<f64>,
    /// Extra bones `[a, b]` with their tube radii.
    pub links: Vec<([usize; 2], f64)>,
    pub joints: Vec<Point>,
    pub active: Vec<bool>,
}

impl Posed {
    fn new() -> Self {
        Posed {
            names: Vec::new(),
            parents: Vec::new(),
            radii: Vec::new(),
            links: Vec::new(),
            joints: Vec::new(),
            active: Vec::new(),
        }
    }

    fn root(&mut self, name: &str, at: Point) -> usize {
        self.push(name, -1, at, 0.0)
    }

    /// A joint at `at` whose bone from `parent` has a tube of radius `r`.
    fn child(&mut self, name: &str, parent: usize, at: Point, r: f64) -> usize {
        self.push(name, parent as i64, at, r)
    }

    /// A joint at `parent + offset`.
    fn off(&mut self, name: &str, parent: usize, offset: Vector, r: f64) -> usize {
        let at = self.joints[parent] + offset;
        self.child(name, parent, at, r)
    }

    fn push(&mut self, name: &str, parent: i64, at: Point, r: f64) -> usize {
        self.names.push(name.to_string());
        self.parents.push(parent);
        self.radii.push(r);
        self.joints.push(at);
        self.active.push(true);
        self.joints.len() - 1
    }

    fn transform(&mut self, iso: &Isometry3<f64>) {
        for p in &mut self.joints {
            *p = iso.transform_point(p);
        }
    }

    /// The tubes of the active bones: the parent tree in joint order, then
    /// the links.
    pub fn capsules(&self) -> Vec<Capsule> {
        let tree = self
            .parents
            .iter()
            .enumerate()
            .filter(|&(j, &p)| p >= 0 && self.active[j] && self.active[p as usize])
            .map(|(j, &p)| Capsule {
                a: self.joints[p as usize],
                b: self.joints[j],
                r: self.radii[j],
            });
        let links = self
            .links
            .iter()
            .filter(|([a, b], _)| self.active[*a] && self.active[*b])
            .map(|&([a, b], r)| Capsule {
                a: self.joints[a],
                b: self.joints[b],
                r,
            });
        tree.chain(links).collect()
    }
}

/// Animation settings that change a shape's pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Motion {
    /// Rate multiplier: pose at frame `t` is the speed-1 pose at `speed * t`.
    pub speed: f64,
    /// Sequence length in frames (the grower's branch grows in its middle
    /// third).
    pub frames: usize,
}

/// The pose of `shape` at frame `t` (analytic; needs no other frame).
pub(crate) fn pose(shape: Shape, t: usize, m: Motion) -> Posed {
    let tau = m.speed * t as f64;
    let mut posed = match shape {
        Shape::Walker => walker(tau),
        Shape::Quadruped => quadruped(tau, None),
        Shape::Octopus => octopus(tau),
        Shape::Grower => quadruped(tau, Some(growth(t, m.frames))),
        Shape::Handle => handle(tau),
    };
    // The rigs are built y-up; output is z-up like the real data in
    // shared/data (a +90° rotation about x).
    for j in &mut posed.joints {
        *j = z_up(j);
    }
    posed
}

/// Rotates a y-up point to z-up: `(x, y, z) → (x, −z, y)`.
pub(crate) fn z_up(p: &Point) -> Point {
    Point::new(p.x, -p.z, p.y)
}

/// Grower's branch length as a fraction of full length: 0 for the first
/// third of the sequence, a smoothstep to 1 over the second third, then 1.
fn growth(t: usize, frames: usize) -> f64 {
    let f = frames.max(3) as f64;
    let u = ((t as f64 - f / 3.0) / (f / 3.0)).clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Unit vector in the sagittal (x-y) plane, `angle` radians forward of
/// straight down, tilted sideways by `side` (a z component before
/// normalising).
fn down(angle: f64, side: f64) -> Vector {
    Vector::new(angle.sin(), -angle.cos(), side).normalize()
}

fn yaw(angle: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector::y_axis(), angle)
}

/// Root transform walking along a circle of radius `radius` starting at the
/// origin heading +x: `arc` is the distance walked.
fn along_circle(arc: f64, radius: f64) -> Isometry3<f64> {
    let h = arc / radius;
    Isometry3::from_parts(
        Translation3::new(radius * h.sin(), 0.0, -radius * (1.0 - h.cos())),
        yaw(h),
    )
}

/// Pelvis, spine, chest, neck and head of a humanoid; returns
/// `(pelvis, chest)`.
fn torso(b: &mut Posed, pelvis_at: Point, nod: f64) -> (usize, usize) {
    let pelvis = b.root("pelvis", pelvis_at);
    let spine = b.off("spine", pelvis, Vector::new(0.01, 0.22, 0.0), 0.12);
    let chest = b.off("chest", spine, Vector::new(0.02, 0.22, 0.0), 0.13);
    let neck = b.off("neck", chest, Vector::new(0.01, 0.13, 0.0), 0.05);
    b.off(
        "head",
        neck,
        Vector::new(nod.sin(), nod.cos(), 0.0) * 0.17,
        0.10,
    );
    (pelvis, chest)
}

/// Shoulder joint of a humanoid on side `s` (+1 left, -1 right).
fn shoulder(b: &mut Posed, chest: usize, s: f64) -> usize {
    let name = if s > 0.0 { "shoulder_l" } else { "shoulder_r" };
    b.off(name, chest, Vector::new(0.0, -0.02, 0.22 * s), 0.05)
}

/// A humanoid leg on side `s` hanging from `pelvis`: thigh `swing` radians
/// forward of vertical, knee bent by `knee` radians.
fn leg(b: &mut Posed, pelvis: usize, s: f64, swing: f64, knee: f64) {
    let sfx = if s > 0.0 { "_l" } else { "_r" };
    let hip = b.off(
        &format!("hip{sfx}"),
        pelvis,
        Vector::new(0.0, -0.06, 0.10 * s),
        0.08,
    );
    let knee_j = b.off(
        &format!("knee{sfx}"),
        hip,
        down(swing, 0.06 * s) * 0.44,
        0.07,
    );
    b.off(
        &format!("foot{sfx}"),
        knee_j,
        down(swing - knee, 0.06 * s) * 0.44,
        0.055,
    );
}

/// Humanoid walking along a wide circle: legs and arms swing with knee and
/// elbow bend, 30-frame gait cycle, 1.8 per 60 frames at speed 1.
fn walker(tau: f64) -> Posed {
    let phi = TAU * tau / 30.0;
    let mut b = Posed::new();
    let (pelvis, chest) = torso(
        &mut b,
        Point::new(0.0, 0.95 + 0.015 * (2.0 * phi).cos(), 0.0),
        0.05 + 0.03 * (2.0 * phi).sin(),
    );
    for s in [1.0, -1.0] {
        let sfx = if s > 0.0 { "_l" } else { "_r" };
        let psi = phi + if s > 0.0 { 0.0 } else { PI };
        let arm = -0.35 * psi.sin();
        let elbow_bend = 0.45 - 0.2 * psi.sin();
        let sh = shoulder(&mut b, chest, s);
        let el = b.off(&format!("elbow{sfx}"), sh, down(arm, 0.2 * s) * 0.29, 0.045);
        b.off(
            &format!("hand{sfx}"),
            el,
            down(arm + elbow_bend, 0.12 * s) * 0.27,
            0.045,
        );
    }
    for s in [1.0, -1.0] {
        let psi = phi + if s > 0.0 { 0.0 } else { PI };
        let c = 0.5 + 0.5 * psi.cos();
        leg(&mut b, pelvis, s, 0.42 * psi.sin(), 0.1 + 0.5 * c * c);
    }
    b.transform(&along_circle(0.03 * tau, 3.6));
    b
}

/// Four-legged trotter with a swinging tail (travelling wave), 24-frame
/// gait cycle, 1.5 per 60 frames at speed 1. With `horn = Some(g)` a horn
/// of `g` × full length grows from the poll (inactive while `g == 0`).
fn quadruped(tau: f64, horn: Option<f64>) -> Posed {
    let phi = TAU * tau / 24.0;
    let bob = 0.01 * (2.0 * phi).cos();
    let mut b = Posed::new();
    let pelvis = b.root("pelvis", Point::new(-0.42, 0.92 + bob, 0.0));
    let spine = b.child("spine", pelvis, Point::new(0.0, 0.94 + bob, 0.0), 0.17);
    let chest = b.child("chest", spine, Point::new(0.42, 0.95 + bob, 0.0), 0.18);
    let nod = 0.06 * phi.sin();
    let neck = b.off(
        "neck",
        chest,
        Vector::new(0.25, 0.28 + nod * 0.5, 0.0),
        0.09,
    );
    b.off(
        "head",
        neck,
        Vector::new(0.26, -0.12 + nod, 0.0).normalize() * 0.29,
        0.08,
    );
    // Trot: diagonal pairs in phase.
    let legs = [
        ("fl", chest, 1.0, 0.0, true),
        ("fr", chest, -1.0, PI, true),
        ("hl", pelvis, 1.0, PI, false),
        ("hr", pelvis, -1.0, 0.0, false),
    ];
    for (name, base, s, ph, front) in legs {
        let psi = phi + ph;
        let swing = 0.35 * psi.sin();
        let c = 0.5 + 0.5 * psi.cos();
        let bend = 0.6 * c * c;
        let (upper, lower) = if front {
            (swing, swing - bend)
        } else {
            (swing + 0.3, swing - 0.3 - bend)
        };
        let hip = b.off(
            &format!("hip_{name}"),
            base,
            Vector::new(0.02, -0.10, 0.12 * s),
            0.08,
        );
        let knee = b.off(
            &format!("knee_{name}"),
            hip,
            down(upper, 0.03 * s) * 0.42,
            0.064,
        );
        b.off(
            &format!("foot_{name}"),
            knee,
            down(lower, 0.03 * s) * 0.42,
            0.054,
        );
    }
    // Tail: pitch droops along the tail, yaw follows a travelling wave.
    let mut prev = pelvis;
    let (mut pitch, mut yw) = (0.45f64, 0.0f64);
    for k in 0..5 {
        let len = if k == 0 { 0.2 } else { 0.12 };
        if k > 0 {
            pitch += 0.12;
            yw += 0.32 * (TAU * tau / 20.0 - 0.8 * k as f64).sin();
        }
        let dir = Vector::new(
            -pitch.cos() * yw.cos(),
            -pitch.sin(),
            pitch.cos() * yw.sin(),
        );
        let r = if k == 0 {
            0.07
        } else {
            0.058 - 0.002 * k as f64
        };
        prev = b.off(&format!("tail_{}", k + 1), prev, dir * len, r);
    }
    if let Some(g) = horn {
        let h1 = b.off(
            "horn_1",
            neck,
            Vector::new(0.5, 1.0, 0.0).normalize() * (0.22 * g),
            0.056,
        );
        let h2 = b.off(
            "horn_2",
            h1,
            Vector::new(1.0, 0.7, 0.0).normalize() * (0.22 * g),
            0.052,
        );
        b.active[h1] = g > 0.0;
        b.active[h2] = g > 0.0;
    }
    b.transform(&along_circle(0.025 * tau, 4.0));
    b
}

/// Number of octopus arms and joints per arm (after the attachment joint).
const ARMS: usize = 8;
const ARM_JOINTS: usize = 6;

/// Eight-armed creature: a mantle and arms of six bones each curling with
/// travelling waves (up to ~35° a joint), 40-frame cycle, drifting slowly.
fn octopus(tau: f64) -> Posed {
    let phi = TAU * tau / 40.0;
    let mut b = Posed::new();
    let body = b.root("body", Point::new(0.0, 0.5 + 0.05 * phi.sin(), 0.0));
    b.off(
        "head",
        body,
        Vector::new(0.05 * (0.5 * phi).sin(), 0.45, 0.0),
        0.28,
    );
    let up = Vector::y();
    for i in 0..ARMS {
        let fi = i as f64;
        let az = TAU * fi / ARMS as f64 + 0.08 * (phi + fi).sin();
        let radial = Vector::new(az.cos(), 0.0, az.sin());
        let tangent = Vector::new(-az.sin(), 0.0, az.cos());
        let mut prev = b.off(&format!("arm{i}_0"), body, radial * 0.25 - up * 0.12, 0.085);
        let (mut pitch, mut lat) = (0.3f64, 0.0f64);
        for k in 1..=ARM_JOINTS {
            let fk = k as f64;
            pitch += 0.14 + 0.55 * (phi - 1.2 * fk + 0.8 * fi).sin();
            lat += 0.12 * (0.7 * phi - 0.7 * fk + 0.3 * fi).sin();
            let dir = radial * (pitch.cos() * lat.cos()) - up * pitch.sin()
                + tangent * (pitch.cos() * lat.sin());
            prev = b.off(&format!("arm{i}_{k}"), prev, dir * 0.16, 0.08 - 0.003 * fk);
        }
    }
    let iso = Isometry3::from_parts(
        Translation3::new(0.01 * tau, 0.0, 0.0),
        yaw(0.2 * (0.3 * phi).sin()),
    );
    b.transform(&iso);
    b
}

/// Standing humanoid facing +z with its right hand on its hip, so upper
/// arm, forearm, a hand-to-pelvis link and the torso form a ring around a
/// clear hole; it sways and waves its left arm (40-frame cycle).
fn handle(tau: f64) -> Posed {
    let phi = TAU * tau / 40.0;
    let mut b = Posed::new();
    let (pelvis, chest) = torso(&mut b, Point::new(0.0, 0.95, 0.0), 0.1 * phi.sin());
    // Left arm waving overhead.
    let sh = shoulder(&mut b, chest, 1.0);
    let abd = 1.5 + 0.25 * (2.0 * phi).sin();
    let el = b.off(
        "elbow_l",
        sh,
        Vector::new(0.1, -abd.cos(), abd.sin()).normalize() * 0.29,
        0.047,
    );
    let w = 0.5 * (2.0 * phi).sin();
    b.off(
        "hand_l",
        el,
        Vector::new(0.1, w.cos(), w.sin()).normalize() * 0.27,
        0.045,
    );
    // Right arm akimbo: the hand rests on the hip.
    let sh = shoulder(&mut b, chest, -1.0);
    let breathe = 0.02 * phi.sin();
    let el = b.off(
        "elbow_r",
        sh,
        Vector::new(-0.06, -0.22 + breathe, -0.28 - breathe),
        0.047,
    );
    let hand_at = b.joints[pelvis] + Vector::new(0.02, 0.06, -0.20);
    let hand = b.child("hand_r", el, hand_at, 0.045);
    b.links.push(([hand, pelvis], 0.045));
    leg(&mut b, pelvis, 1.0, 0.05, 0.1);
    leg(&mut b, pelvis, -1.0, -0.03, 0.08);
    // Sway: roll about the forward axis at the feet, slow yaw, then turn
    // the body's forward (+x) towards +z.
    let roll = UnitQuaternion::from_axis_angle(&Vector::x_axis(), 0.05 * phi.sin());
    let iso = Isometry3::from_parts(
        Translation3::identity(),
        yaw(-PI / 2.0 + 0.2 * (0.5 * phi).sin()) * roll,
    );
    b.transform(&iso);
    b
}
