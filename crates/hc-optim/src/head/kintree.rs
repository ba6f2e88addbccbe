//! Kinematic trees: each joint's parent, listed parents-first.

use crate::error::{OptimError, Result};

/// A rooted tree of joints in which joint 0 is the root and every other joint's parent
/// has a smaller index, so transforms can be chained in one pass in index order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KinematicTree {
    parents: Vec<Option<usize>>,
}

impl KinematicTree {
    /// Build from each joint's parent (`None` for the root, which must be joint 0).
    /// `origin` names the data in errors.
    pub fn new(parents: Vec<Option<usize>>, origin: &str) -> Result<Self> {
        let bad = |reason: String| OptimError::BadKinematicTree {
            origin: origin.to_string(),
            reason,
        };
        match parents.first() {
            None => return Err(bad("no joints".into())),
            Some(Some(p)) => return Err(bad(format!("joint 0 must be the root, has parent {p}"))),
            Some(None) => {}
        }
        for (k, p) in parents.iter().enumerate().skip(1) {
            match p {
                None => return Err(bad(format!("joint {k} is a second root"))),
                Some(p) if *p >= k => {
                    return Err(bad(format!(
                        "joint {k} has parent {p}; parents must come before children"
                    )));
                }
                Some(_) => {}
            }
        }
        Ok(KinematicTree { parents })
    }

    /// Parse a `[2, J]` kintree table as in the FLAME/SMPL pickles: row 0 holds parents
    /// (the root's is −1 or any value ≥ J, e.g. 4294967295 from a uint32 export), row 1
    /// the joint ids, which must be `0..J` in order. `values` is row-major.
    pub fn from_kintree_table(values: &[i64], num_joints: usize, origin: &str) -> Result<Self> {
        if values.len() != 2 * num_joints {
            return Err(OptimError::BadShape {
                origin: origin.to_string(),
                key: "kintree_table".into(),
                found: vec![values.len()],
                expected: format!("[2, {num_joints}]"),
            });
        }
        let (parent_row, id_row) = values.split_at(num_joints);
        if let Some((k, &id)) = id_row.iter().enumerate().find(|&(k, &id)| id != k as i64) {
            return Err(OptimError::BadKinematicTree {
                origin: origin.to_string(),
                reason: format!(
                    "kintree_table[1][{k}] = {id}; joint ids must be 0..{num_joints} in order"
                ),
            });
        }
        let parents = parent_row
            .iter()
            .map(|&p| usize::try_from(p).ok().filter(|&p| p < num_joints))
            .collect();
        KinematicTree::new(parents, origin)
    }

    /// FLAME's tree: global → neck → {jaw, left eye, right eye}.
    pub fn flame() -> Self {
        KinematicTree {
            parents: vec![None, Some(0), Some(1), Some(1), Some(1)],
        }
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.parents.len()
    }

    /// Always false: a tree has a root.
    pub fn is_empty(&self) -> bool {
        self.parents.is_empty()
    }

    /// Parent of joint `k` (`None` for the root).
    pub fn parent(&self, k: usize) -> Option<usize> {
        self.parents.get(k).copied().flatten()
    }

    /// All parents.
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }
}
