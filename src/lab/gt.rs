//! Ground-truth rigs (`gt.json`, DESIGN.md "Ground truth and metrics") and
//! their bone samples.

use crate::types::skeleton::Skeleton;
use crate::types::Point;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// Ground truth of an animated sequence: a joint hierarchy and the joint
/// positions in every frame.
///
/// Serialized as DESIGN.md's `gt.json`:
/// `{"joints":[names],"parents":[i or -1],"frames":[[[x,y,z] per joint] per frame],
///   "active":[[bool per joint] per frame],"diag":bbox_diagonal}`.
/// Unknown keys are ignored when reading; `active` defaults to all true.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Joint names.
    pub joints: Vec<String>,
    /// Parent joint index of each joint, or -1 for a root.
    pub parents: Vec<i64>,
    /// Joint positions per frame (input units).
    pub frames: Vec<Vec<[f64; 3]>>,
    /// Whether each joint exists in each frame (a growing branch is inactive
    /// before it appears). Empty means all active.
    #[serde(default)]
    pub active: Vec<Vec<bool>>,
    /// Bounding-box diagonal (input units): every metric length is a
    /// fraction of it.
    pub diag: f64,
    /// Extra bones `[a, b]` between joints that the parent tree cannot
    /// express, such as the one closing a loop (a hand resting on a hip).
    /// An addition to the DESIGN.md format: absent means none, and readers
    /// that do not know it still read the tree.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub links: Vec<[usize; 2]>,
}

/// One ground-truth bone sample: a point on a bone, identified by the bone
/// and its position along it so that the same sample can be followed from
/// frame to frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneSample {
    /// Index of the bone in [`GroundTruth::bones`].
    pub bone: usize,
    /// Index of the sample along its bone, 0 at the parent joint.
    pub k: usize,
    /// Position in this frame.
    pub at: Point,
}

/// Errors reading or checking a ground-truth file.
#[derive(Debug, thiserror::Error)]
pub enum GtError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the expected shape.
    #[error("{path}: not a ground-truth file: {message}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

impl GroundTruth {
    /// Reads and checks a `gt.json`.
    pub fn load(path: &Path) -> Result<Self, GtError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| GtError::Io {
            path: p.clone(),
            source,
        })?;
        let gt: GroundTruth = serde_json::from_str(&text).map_err(|e| GtError::Format {
            path: p.clone(),
            message: e.to_string(),
        })?;
        gt.check()
            .map_err(|message| GtError::Format { path: p, message })?;
        Ok(gt)
    }

    /// Writes the file as JSON.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string(self).map_err(std::io::Error::other)?;
        std::fs::write(path, text)
    }

    /// Checks array shapes and parent indices.
    pub fn check(&self) -> Result<(), String> {
        let n = self.joints.len();
        if self.parents.len() != n {
            return Err(format!("{} parents for {} joints", self.parents.len(), n));
        }
        if let Some(&p) = self.parents.iter().find(|&&p| p < -1 || p >= n as i64) {
            return Err(format!("parent index {p} out of range"));
        }
        // A parent chain longer than the rig has joints runs round a cycle.
        if let Some(j) = (0..n).find(|&j| {
            let mut at = j as i64;
            (0..=n).all(|_| {
                at = if at >= 0 {
                    self.parents[at as usize]
                } else {
                    -1
                };
                at >= 0
            })
        }) {
            return Err(format!("the parents of joint {j} run round a cycle"));
        }
        if let Some(f) = self.frames.iter().position(|f| f.len() != n) {
            return Err(format!(
                "frame {f} has {} joints, expected {n}",
                self.frames[f].len()
            ));
        }
        if !self.active.is_empty() && self.active.len() != self.frames.len() {
            return Err(format!(
                "{} active rows for {} frames",
                self.active.len(),
                self.frames.len()
            ));
        }
        if let Some(f) = self.active.iter().position(|a| a.len() != n) {
            return Err(format!(
                "active row {f} has {} entries, expected {n}",
                self.active[f].len()
            ));
        }
        if let Some(l) = self
            .links
            .iter()
            .find(|l| l[0] >= n || l[1] >= n || l[0] == l[1])
        {
            return Err(format!("link {l:?} out of range"));
        }
        if !(self.diag.is_finite() && self.diag > 0.0) {
            return Err(format!("diag must be positive, is {}", self.diag));
        }
        Ok(())
    }

    /// Whether joint `j` exists in frame `t`.
    pub fn is_active(&self, t: usize, j: usize) -> bool {
        self.active.get(t).is_none_or(|row| row[j])
    }

    /// Position of joint `j` in frame `t`.
    pub fn joint(&self, t: usize, j: usize) -> Point {
        let [x, y, z] = self.frames[t][j];
        Point::new(x, y, z)
    }

    /// Bones as `(parent, child)` joint pairs: the parent tree in child
    /// order, then the extra `links`.
    pub fn bones(&self) -> Vec<(usize, usize)> {
        self.parents
            .iter()
            .enumerate()
            .filter(|(_, &p)| p >= 0)
            .map(|(j, &p)| (p as usize, j))
            .chain(self.links.iter().map(|&[a, b]| (a, b)))
            .collect()
    }

    /// The active bones of frame `t` as segments between their joints
    /// (input units): what `render --truth` draws.
    pub fn segments(&self, t: usize) -> Vec<[Point; 2]> {
        self.bones()
            .into_iter()
            .filter(|&b| self.bone_active(t, b))
            .map(|(a, b)| [self.joint(t, a), self.joint(t, b)])
            .collect()
    }

    /// The rig of frame `t` as a skeleton: one node per active joint at
    /// its position (input units), one edge per active bone, node ids the
    /// joint indices. A stand-in for a perfect skeleton in studies.
    pub fn skeleton(&self, t: usize) -> Skeleton {
        let nodes = (0..self.joints.len()).map(|j| self.joint(t, j)).collect();
        let edges = self
            .bones()
            .into_iter()
            .filter(|&b| self.bone_active(t, b))
            .map(|(a, b)| [a, b])
            .collect();
        let active: Vec<bool> = (0..self.joints.len())
            .map(|j| self.is_active(t, j))
            .collect();
        crate::geometry::graph_ops::keep_nodes(&Skeleton::new(nodes, edges), &active)
    }

    /// Whether bone `(a, b)` exists in frame `t` (both joints active).
    pub fn bone_active(&self, t: usize, (a, b): (usize, usize)) -> bool {
        self.is_active(t, a) && self.is_active(t, b)
    }

    /// Number of leaf joints in frame `t`: joints on exactly one active bone.
    pub fn leaf_count(&self, t: usize) -> usize {
        let n = self.joints.len();
        let mut degree = vec![0usize; n];
        for (p, c) in self.bones() {
            if self.bone_active(t, (p, c)) {
                degree[p] += 1;
                degree[c] += 1;
            }
        }
        (0..n).filter(|&j| degree[j] == 1).count()
    }

    /// Samples along every active bone of frame `t`, about `step` apart
    /// (input units). The sample count of a bone is the same in every frame
    /// (set by its longest length over the sequence), so `(bone, k)`
    /// identifies one body point through time.
    pub fn bone_samples(&self, t: usize, step: f64) -> Vec<BoneSample> {
        let mut out = Vec::new();
        for (bone, (p, c)) in self.bones().into_iter().enumerate() {
            if !self.bone_active(t, (p, c)) {
                continue;
            }
            let n = self.samples_on_bone(p, c, step);
            let (a, b) = (self.joint(t, p), self.joint(t, c));
            for k in 0..n {
                let u = k as f64 / (n - 1) as f64;
                out.push(BoneSample {
                    bone,
                    k,
                    at: a + (b - a) * u,
                });
            }
        }
        out
    }

    /// The rig's chains, the runs of bones between its forks and leaves:
    /// their names and, per bone of [`Self::bones`], the chain it is on. A
    /// chain is named after the joint it ends in away from the root (a
    /// leaf, or the joint where it forks again): `Tail_7`, `Hand_L`.
    pub fn chains(&self) -> (Vec<String>, Vec<usize>) {
        let n = self.joints.len();
        let mut children = vec![Vec::new(); n];
        for (j, &p) in self.parents.iter().enumerate() {
            if p >= 0 && (p as usize) < n {
                children[p as usize].push(j);
            }
        }
        let mut names: Vec<String> = Vec::new();
        let mut index = HashMap::new();
        let chain = self
            .bones()
            .into_iter()
            .map(|(_, mut c)| {
                // At most n steps: `check` rejects a cycle, a rig built in
                // code may not have been checked.
                for _ in 0..n {
                    match children[c][..] {
                        [only] => c = only,
                        _ => break,
                    }
                }
                *index.entry(c).or_insert_with(|| {
                    names.push(self.joints[c].clone());
                    names.len() - 1
                })
            })
            .collect();
        (names, chain)
    }

    fn samples_on_bone(&self, p: usize, c: usize, step: f64) -> usize {
        let longest = (0..self.frames.len())
            .map(|t| (self.joint(t, c) - self.joint(t, p)).norm())
            .fold(0.0, f64::max);
        ((longest / step).ceil() as usize + 1).max(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_bone() -> GroundTruth {
        GroundTruth {
            joints: vec!["a".into(), "b".into(), "c".into()],
            parents: vec![-1, 0, 1],
            frames: vec![
                vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
                vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.5, 0.0, 0.0]],
            ],
            active: vec![vec![true, true, true], vec![true, true, false]],
            diag: 2.0,
            links: vec![],
        }
    }

    #[test]
    fn chains_run_between_forks_and_leaves() {
        // a - b - c forks into c - d - e and c - f.
        let joints: Vec<String> = ["a", "b", "c", "d", "e", "f"].map(String::from).into();
        let gt = GroundTruth {
            parents: vec![-1, 0, 1, 2, 3, 2],
            frames: vec![vec![[0.0; 3]; joints.len()]],
            joints,
            active: vec![],
            diag: 1.0,
            links: vec![],
        };
        let (names, chain) = gt.chains();
        assert_eq!(names, vec!["c", "e", "f"]);
        assert_eq!(chain, vec![0, 0, 1, 1, 2]);
        assert!(gt.check().is_ok());
        // Parents that run round a cycle are no rig.
        let cycle = GroundTruth {
            parents: vec![-1, 2, 1, -1, -1, -1],
            ..gt
        };
        assert!(cycle.check().unwrap_err().contains("cycle"));
        // Unchecked, its chains still end.
        assert_eq!(cycle.chains().1.len(), 2);
    }

    #[test]
    fn the_rig_of_a_frame_has_its_active_bones_only() {
        let gt = two_bone();
        assert_eq!(gt.segments(0).len(), 2);
        assert_eq!(
            gt.segments(1),
            vec![[Point::origin(), Point::new(1.0, 0.0, 0.0)]]
        );
        let s = gt.skeleton(1);
        assert_eq!((s.len(), s.edges.len()), (2, 1));
        assert_eq!(s.ids, vec![0, 1]);
        assert_eq!(gt.skeleton(0).topology().endpoints, 2);
    }

    #[test]
    fn samples_keep_their_count_and_respect_active() {
        let gt = two_bone();
        assert!(gt.check().is_ok());
        let s0 = gt.bone_samples(0, 0.1);
        let s1 = gt.bone_samples(1, 0.1);
        assert_eq!(s0.len(), 22);
        assert_eq!(s1.len(), 11);
        assert_eq!(gt.leaf_count(0), 2);
    }

    #[test]
    fn reads_without_active() {
        let gt: GroundTruth =
            serde_json::from_str(r#"{"joints":["a","b"],"parents":[-1,0],"frames":[[[0,0,0],[1,0,0]]],"diag":1,"extra":3}"#)
                .unwrap();
        assert!(gt.check().is_ok());
        assert!(gt.is_active(0, 1));
    }
}
