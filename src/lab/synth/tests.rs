//! Tests of the synthetic sequences.

use super::surface::{segment_segment_dist2, Tubes};
use super::*;

fn opts(points: usize, frames: usize) -> SynthOptions {
    SynthOptions {
        points,
        frames,
        ..SynthOptions::default()
    }
}

/// Hop distances between joints in the GT graph (tree + links).
fn hops(gt: &GroundTruth) -> Vec<Vec<usize>> {
    let n = gt.joints.len();
    let mut adj = vec![Vec::new(); n];
    for (a, b) in gt.bones() {
        adj[a].push(b);
        adj[b].push(a);
    }
    (0..n)
        .map(|s| {
            let mut d = vec![usize::MAX; n];
            d[s] = 0;
            let mut q = std::collections::VecDeque::from([s]);
            while let Some(u) = q.pop_front() {
                for &v in &adj[u] {
                    if d[v] == usize::MAX {
                        d[v] = d[u] + 1;
                        q.push_back(v);
                    }
                }
            }
            d
        })
        .collect()
}

#[test]
#[ignore]
fn report_shapes() {
    for shape in Shape::ALL {
        let s = Synth::new(shape, &opts(20000, 60));
        let gt = s.ground_truth();
        let h = hops(gt);
        let bones = gt.bones();
        let mut worst = (f64::INFINITY, 0, 0, 0);
        for t in 0..60 {
            let caps = s.capsules(t);
            let act: Vec<_> = bones.iter().filter(|b| gt.bone_active(t, **b)).collect();
            for i in 0..caps.len() {
                for j in 0..i {
                    let (a, b) = (act[i], act[j]);
                    let d = [h[a.0][b.0], h[a.0][b.1], h[a.1][b.0], h[a.1][b.1]];
                    let deep = |x: &(usize, usize)| h[0][x.0].min(h[0][x.1]) >= 2;
                    if *d.iter().min().unwrap() < 3
                        || (shape == Shape::Octopus && !(deep(a) && deep(b)))
                    {
                        continue;
                    }
                    let (ci, cj) = (caps[i], caps[j]);
                    let gap =
                        segment_segment_dist2(&ci.a, &ci.b, &cj.a, &cj.b).sqrt() - ci.r - cj.r;
                    if gap < worst.0 {
                        worst = (gap, i, j, t);
                    }
                }
            }
        }
        let minr = s
            .capsules(0)
            .iter()
            .map(|c| c.r)
            .fold(f64::INFINITY, f64::min);
        let (g, i, j, t) = worst;
        let name = |k: usize| {
            let (a, b) = bones[k];
            format!("{}-{}", gt.joints[a], gt.joints[b])
        };
        println!(
            "{:10} joints {} bones {} leaves {}->{} diag {:.3} minr/diag {:.4} worst gap/diag {:.4} ({} vs {} at {t})",
            shape.name(),
            gt.joints.len(),
            bones.len(),
            gt.leaf_count(0),
            gt.leaf_count(59),
            gt.diag,
            minr / gt.diag,
            g / gt.diag,
            name(i),
            name(j)
        );
        let time = |scan: bool| {
            let s = Synth::new(
                shape,
                &SynthOptions {
                    scan,
                    ..opts(20000, 60)
                },
            );
            let t0 = std::time::Instant::now();
            let n: usize = (0..20).map(|t| s.frame_points(t).len()).sum();
            (n / 20, t0.elapsed() / 20)
        };
        let ((n1, e1), (n2, e2)) = (time(false), time(true));
        println!("   per frame: {n1} points in {e1:?}; scan: {n2} points in {e2:?}");
    }
}

/// Checks every point lies on the union boundary: on some capsule's
/// surface and inside none.
fn assert_on_boundary(s: &Synth, t: usize, pts: &[Point]) {
    let tubes = Tubes::new(&s.capsules(t));
    let tol = 1e-9 * s.ground_truth().diag;
    for p in pts {
        let (unsigned, signed) = tubes.surface_distances(p);
        assert!(
            unsigned <= tol,
            "{:?} frame {t}: {unsigned} off the surface",
            s.shape()
        );
        assert!(
            signed >= -tol,
            "{:?} frame {t}: {signed} inside a tube",
            s.shape()
        );
    }
}

#[test]
fn same_seed_same_points_in_any_order() {
    let o = opts(2000, 10);
    let a = Synth::new(Shape::Walker, &o);
    let b = Synth::new(Shape::Walker, &o);
    let a3 = a.frame_points(3);
    let a1 = a.frame_points(1);
    assert_eq!(b.frame_points(1), a1);
    assert_eq!(b.frame_points(3), a3);
    assert_ne!(a1, a3);
    let c = Synth::new(Shape::Walker, &SynthOptions { seed: 2, ..o });
    assert_ne!(c.frame_points(1), a1);
    assert_eq!(a.ground_truth(), c.ground_truth());
}

#[test]
fn point_counts_within_ten_percent() {
    for shape in Shape::ALL {
        for scan in [false, true] {
            let s = Synth::new(
                shape,
                &SynthOptions {
                    scan,
                    ..opts(3000, 12)
                },
            );
            let counts: Vec<usize> = (0..12).map(|t| s.frame_points(t).len()).collect();
            for &n in &counts {
                assert!((2700..=3300).contains(&n), "{shape:?} scan {scan}: {n}");
            }
            assert!(counts.iter().any(|&n| n != counts[0]), "count never varies");
        }
    }
}

#[test]
fn points_lie_on_the_union_boundary() {
    for shape in Shape::ALL {
        let s = Synth::new(shape, &opts(3000, 30));
        for t in [0, 17, 29] {
            assert_on_boundary(&s, t, &s.frame_points(t));
        }
    }
}

#[test]
fn ground_truth_bones_are_the_tube_axes() {
    for shape in Shape::ALL {
        let s = Synth::new(shape, &opts(1000, 30));
        let gt = s.ground_truth();
        assert!(gt.check().is_ok());
        assert_eq!(gt.frames.len(), 30);
        assert_eq!(gt.active.len(), 30);
        let mut diag = 0.0;
        for t in 0..30 {
            let caps = s.capsules(t);
            let bones: Vec<_> = gt
                .bones()
                .into_iter()
                .filter(|&b| gt.bone_active(t, b))
                .collect();
            assert_eq!(caps.len(), bones.len());
            for (c, (a, b)) in caps.iter().zip(bones) {
                assert_eq!(c.a, gt.joint(t, a));
                assert_eq!(c.b, gt.joint(t, b));
                assert!(c.r >= 0.019 * gt.diag, "{shape:?}: radius {} thin", c.r);
            }
            let (lo, hi) = Tubes::new(&caps).bounds().unwrap();
            diag += (hi - lo).norm() / 30.0;
        }
        assert!((gt.diag - diag).abs() < 1e-9 * diag);
        // Trees, except the handle's one loop.
        let cycles = gt.bones().len() + 1 - gt.joints.len();
        assert_eq!(cycles, usize::from(shape == Shape::Handle), "{shape:?}");
        assert!(hops(gt)[0].iter().all(|&h| h != usize::MAX), "connected");
    }
}

#[test]
fn scan_keeps_only_visible_points() {
    for shape in [Shape::Walker, Shape::Octopus] {
        let o = opts(3000, 20);
        let s = Synth::new(
            shape,
            &SynthOptions {
                scan: true,
                ..o.clone()
            },
        );
        let eye = s.camera();
        for t in [0, 11] {
            let caps = s.capsules(t);
            let pts = s.frame_points(t);
            assert_on_boundary(&s, t, &pts);
            for p in &pts {
                // The capsule the point lies on, its normal, and a
                // brute-force occlusion test against all the others.
                let k = (0..caps.len())
                    .min_by(|&i, &j| {
                        let di = caps[i].signed_distance(p).abs();
                        let dj = caps[j].signed_distance(p).abs();
                        di.total_cmp(&dj)
                    })
                    .unwrap();
                assert!(caps[k].normal_at(p).dot(&(eye - p)) > -1e-9, "back-facing");
                for (j, c) in caps.iter().enumerate() {
                    let d2 = segment_segment_dist2(p, &eye, &c.a, &c.b);
                    assert!(j == k || d2 >= c.r * c.r * (1.0 - 1e-6), "occluded");
                }
            }
            // A full sample is far from entirely visible.
            let full = Synth::new(shape, &o);
            let tubes = Tubes::new(&caps);
            let samples = full.samples(t);
            let seen = samples
                .iter()
                .filter(|x| scan::visible(&tubes, x, &eye))
                .count();
            let back = samples
                .iter()
                .filter(|x| x.n.dot(&(eye - x.p)) <= 0.0)
                .count();
            let f = seen as f64 / samples.len() as f64;
            assert!(f < 0.6, "{shape:?}: {f} visible");
            assert!(back as f64 > 0.3 * samples.len() as f64);
            assert!(seen + back < samples.len(), "{shape:?}: nothing occluded");
        }
    }
}

#[test]
fn grower_branch_appears_late() {
    let s = Synth::new(Shape::Grower, &opts(3000, 30));
    let gt = s.ground_truth();
    let horn: Vec<usize> = (0..gt.joints.len())
        .filter(|&j| gt.joints[j].starts_with("horn"))
        .collect();
    assert_eq!(horn.len(), 2);
    let all_bones = gt.bones().len();
    for t in 0..10 {
        assert!(horn.iter().all(|&j| !gt.is_active(t, j)), "frame {t}");
        assert_eq!(s.capsules(t).len(), all_bones - 2);
    }
    for t in 11..30 {
        assert!(horn.iter().all(|&j| gt.is_active(t, j)), "frame {t}");
    }
    assert_eq!(gt.leaf_count(0) + 1, gt.leaf_count(29));
    // Late, points sit around the horn tip; early, nothing is near where it
    // will be (relative to the neck).
    let (tip, neck) = (horn[1], gt.joints.iter().position(|n| n == "neck").unwrap());
    let r = s.capsules(29).last().unwrap().r;
    let late = s.frame_points(29);
    let near =
        |pts: &[Point], at: Point| pts.iter().filter(|p| (*p - at).norm() < 1.01 * r).count();
    assert!(near(&late, gt.joint(29, tip)) > 5);
    let offset = gt.joint(29, tip) - gt.joint(29, neck);
    let early_at = gt.joint(0, neck) + offset;
    assert_eq!(near(&s.frame_points(0), early_at), 0);
}

#[test]
fn handle_has_one_link_around_a_hole() {
    for scan in [false, true] {
        let s = Synth::new(
            Shape::Handle,
            &SynthOptions {
                scan,
                ..opts(4000, 40)
            },
        );
        let gt = s.ground_truth();
        assert_eq!(gt.links.len(), 1);
        let j = |n: &str| gt.joints.iter().position(|x| x == n).unwrap();
        let ring = [j("spine"), j("shoulder_r"), j("elbow_r"), j("hand_r")];
        let arm = s
            .capsules(0)
            .iter()
            .map(|c| c.r)
            .fold(f64::INFINITY, f64::min);
        for t in [0, 13, 27, 39] {
            let centre = Point::from(
                ring.iter()
                    .map(|&k| gt.joint(t, k).coords)
                    .sum::<crate::types::Vector>()
                    / 4.0,
            );
            let clear = Tubes::new(&s.capsules(t)).surface_distances(&centre).1;
            assert!(clear > 2.0 * arm, "frame {t}: hole radius {clear}");
            let nearest = s
                .frame_points(t)
                .iter()
                .map(|p| (p - centre).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest > 2.0 * arm,
                "frame {t}: point {nearest} from the centre"
            );
        }
    }
}

#[test]
fn holes_noise_and_outliers() {
    let o = opts(3000, 10);
    let clean = Synth::new(Shape::Quadruped, &o).frame_points(4);
    let holed = Synth::new(
        Shape::Quadruped,
        &SynthOptions {
            holes: 3,
            ..o.clone()
        },
    );
    let h = holed.frame_points(4);
    assert!(h.len() < clean.len() - 20, "{} of {}", h.len(), clean.len());
    assert!(h.iter().all(|p| clean.contains(p)));

    let noisy = Synth::new(
        Shape::Quadruped,
        &SynthOptions {
            noise: 0.005,
            ..o.clone()
        },
    );
    let sigma = 0.005 * noisy.ground_truth().diag;
    let tubes = Tubes::new(&noisy.capsules(4));
    let pts = noisy.frame_points(4);
    assert_eq!(pts.len(), clean.len());
    let mean = pts
        .iter()
        .map(|p| tubes.surface_distances(p).0)
        .sum::<f64>()
        / pts.len() as f64;
    // The mean |normal offset| of 3D Gaussian noise is sigma·sqrt(2/π).
    assert!(
        mean > 0.5 * sigma && mean < 1.2 * sigma,
        "{mean} vs {sigma}"
    );

    let with = Synth::new(
        Shape::Quadruped,
        &SynthOptions {
            outliers: 0.05,
            ..o
        },
    )
    .frame_points(4);
    let n = clean.len();
    assert_eq!(with.len(), n + (0.05 * n as f64).round() as usize);
    assert_eq!(&with[..n], &clean[..]);
}

#[test]
fn frames_beyond_the_sequence_work() {
    let s = Synth::new(Shape::Octopus, &opts(1000, 5));
    assert_on_boundary(&s, 50, &s.frame_points(50));
}

/// Parses a PLY header at the start of `bytes`: `(vertex count, header
/// length, binary)`.
fn ply_header(bytes: &[u8]) -> (usize, usize, bool) {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let text = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(text.starts_with("ply\n"));
    let count = text
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .parse()
        .unwrap();
    (count, end, text.contains("binary_little_endian"))
}

#[test]
fn written_files_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let o = opts(1500, 3);
    let gt = write_sequence(Shape::Handle, &o, dir.path()).unwrap();
    let back = GroundTruth::load(&dir.path().join("gt.json")).unwrap();
    // serde_json's default float parsing may be off by an ulp.
    assert_eq!(
        (&back.joints, &back.parents, &back.active, &back.links),
        (&gt.joints, &gt.parents, &gt.active, &gt.links)
    );
    assert!((back.diag - gt.diag).abs() < 1e-12);
    for (a, b) in back.frames.iter().flatten().zip(gt.frames.iter().flatten()) {
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-12));
    }
    let s = Synth::new(Shape::Handle, &o);
    for t in 0..3 {
        let bytes = std::fs::read(dir.path().join(format!("frames/frame_{t:04}.ply"))).unwrap();
        let (n, head, binary) = ply_header(&bytes);
        assert!(binary);
        assert_eq!(n, s.frame_points(t).len());
        assert_eq!(bytes.len(), head + 12 * n);
    }

    let ascii = SynthOptions {
        ascii: true,
        ..o.clone()
    };
    write_sequence(Shape::Walker, &ascii, &dir.path().join("a")).unwrap();
    let text = std::fs::read(dir.path().join("a/frames/frame_0002.ply")).unwrap();
    let (n, head, binary) = ply_header(&text);
    assert!(!binary);
    assert_eq!(
        std::str::from_utf8(&text[head..]).unwrap().lines().count(),
        n
    );

    let mut stream = Vec::new();
    write_stream(Shape::Handle, &o, &mut stream).unwrap();
    let mut rest = &stream[..];
    for t in 0..3 {
        let (n, head, _) = ply_header(rest);
        assert_eq!(n, s.frame_points(t).len());
        rest = &rest[head + 12 * n..];
    }
    assert!(rest.is_empty());
}

#[test]
fn command_line_defaults_match_default() {
    use clap::Parser;
    #[derive(Parser)]
    struct Cli {
        #[arg(long, value_enum)]
        shape: Shape,
        #[command(flatten)]
        opts: SynthOptions,
    }
    let cli = Cli::parse_from(["synth", "--shape", "octopus"]);
    assert_eq!(cli.shape, Shape::Octopus);
    assert_eq!(cli.opts, SynthOptions::default());
    let cli = Cli::parse_from([
        "synth", "--shape", "handle", "--scan", "--noise", "0.005", "--frames", "9",
    ]);
    assert!(cli.opts.scan);
    assert_eq!((cli.opts.noise, cli.opts.frames), (0.005, 9));
    for s in Shape::ALL {
        assert_eq!(
            clap::ValueEnum::to_possible_value(&s).unwrap().get_name(),
            s.name()
        );
    }
}
