//! Repair of fold-overs: faces a stage turned over are undone by pulling their vertices back
//! toward where the stage started.
//!
//! A stage's offsets can flip small faces where the surface folds tightly (on ICT's head,
//! mostly the lips and around the eyes): both sides of a fold are pulled to the same scan
//! points and the thin faces between them turn over, a fraction of a millimetre of motion.
//! Such a face is not visible in the error, but it breaks normals, renders and the UV bake. [`unfold`] finds
//! every face whose normal points against the template's, halves the stage's offset at its
//! corners, and repeats (a halving can turn a neighbour over, which the next round sees),
//! then puts the corners still on a flipped face back where the stage started. Vertices on
//! no flipped face keep their offsets exactly. The paper has no such step.

use glam::Vec3;
use hc_geom::mesh::face_normals;
use hc_geom::{GeomError, TriMesh};
use serde::{Deserialize, Serialize};

/// Passes of putting corners back at the start after the halvings.
const MAX_RESET_PASSES: usize = 16;

/// What [`unfold`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct UnfoldReport {
    /// Faces flipped before the repair.
    pub flipped_before: usize,
    /// Faces still flipped after it (flipped at the start already, or degenerate there).
    pub flipped_after: usize,
    /// Vertices whose offset the repair changed.
    pub vertices_moved: usize,
    /// Halving rounds run.
    pub rounds: usize,
}

/// The faces of `template` moved by `offsets` (`[V]`) whose normal points against the
/// template's own (`n_moved · n_template < 0`, as `flipped_face_fraction` counts them).
pub fn flipped_faces(template: &TriMesh, offsets: &[Vec3]) -> Result<Vec<usize>, GeomError> {
    flipped_against(&face_normals(template), template, offsets)
}

/// [`flipped_faces`] with the template's face normals `reference` (`[F]`) given.
fn flipped_against(
    reference: &[Vec3],
    template: &TriMesh,
    offsets: &[Vec3],
) -> Result<Vec<usize>, GeomError> {
    let moved = face_normals(&template.displaced(offsets)?);
    Ok(reference
        .iter()
        .zip(&moved)
        .enumerate()
        .filter(|(_, (x, y))| x.dot(**y) < 0.0)
        .map(|(f, _)| f)
        .collect())
}

/// Undo the fold-overs of a stage that moved `template + start` to `template + offsets`
/// (both `[V]`): at most `max_rounds` rounds, each halving `offsets − start` at every corner
/// of a flipped face; then the corners still on one get `start` (repeated while that turns
/// neighbours over). Returns the repaired offsets and what was done. `max_rounds = 0` only
/// puts the corners of flipped faces back at `start`. Faces flipped at `start` itself stay
/// flipped.
pub fn unfold(
    template: &TriMesh,
    start: &[Vec3],
    offsets: &[Vec3],
    max_rounds: usize,
) -> Result<(Vec<Vec3>, UnfoldReport), GeomError> {
    let v = template.num_vertices();
    if start.len() != v {
        return Err(GeomError::ShapeMismatch(format!(
            "the template has {v} vertices but unfold got {} start offsets",
            start.len()
        )));
    }
    let reference = face_normals(template);
    let mut current = offsets.to_vec();
    let mut flipped = flipped_against(&reference, template, &current)?;
    let mut report = UnfoldReport {
        flipped_before: flipped.len(),
        ..UnfoldReport::default()
    };
    let mut touched = vec![false; v];
    let corners = |faces: &[usize]| -> Vec<usize> {
        let mut c: Vec<usize> = faces
            .iter()
            .flat_map(|&f| template.faces()[f].map(|i| i as usize))
            .collect();
        c.sort_unstable();
        c.dedup();
        c
    };
    while !flipped.is_empty() && report.rounds < max_rounds {
        for i in corners(&flipped) {
            current[i] = start[i] + 0.5 * (current[i] - start[i]);
            touched[i] = true;
        }
        report.rounds += 1;
        flipped = flipped_against(&reference, template, &current)?;
    }
    // Putting a corner back can turn a neighbour over: repeat until no corner of a flipped
    // face has an offset left to take back (a few passes; bounded all the same).
    for _ in 0..MAX_RESET_PASSES {
        let mut changed = false;
        for i in corners(&flipped) {
            if current[i] != start[i] {
                current[i] = start[i];
                touched[i] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        flipped = flipped_against(&reference, template, &current)?;
    }
    report.flipped_after = flipped.len();
    report.vertices_moved = touched
        .iter()
        .zip(current.iter().zip(offsets))
        .filter(|(t, (a, b))| **t && a != b)
        .count();
    Ok((current, report))
}

#[cfg(test)]
mod tests {
    use glam::Vec3;
    use hc_geom::mesh::primitives::grid_plane;
    use proptest::prelude::*;

    use super::{flipped_faces, unfold};

    /// A 5 × 5 grid on [0, 1]² with its centre vertex (12) pushed across its neighbours.
    fn folded() -> (hc_geom::TriMesh, Vec<Vec3>) {
        let grid = grid_plane(5, 1.0);
        let mut offsets = vec![Vec3::ZERO; grid.num_vertices()];
        offsets[12] = Vec3::new(0.4, 0.0, 0.01);
        (grid, offsets)
    }

    #[test]
    fn a_fold_is_undone_and_nothing_else_moves() {
        let (grid, offsets) = folded();
        let before = flipped_faces(&grid, &offsets).unwrap();
        assert!(!before.is_empty());
        let start = vec![Vec3::ZERO; grid.num_vertices()];
        let (repaired, report) = unfold(&grid, &start, &offsets, 8).unwrap();
        assert_eq!(report.flipped_before, before.len());
        assert_eq!(report.flipped_after, 0);
        assert!(flipped_faces(&grid, &repaired).unwrap().is_empty());
        // Only the corners of flipped faces move, each toward its start.
        let corners: Vec<usize> = before
            .iter()
            .flat_map(|&f| grid.faces()[f].map(|i| i as usize))
            .collect();
        for (i, (a, b)) in repaired.iter().zip(&offsets).enumerate() {
            if !corners.contains(&i) {
                assert_eq!(a, b, "vertex {i} moved");
            }
        }
        // The pushed vertex keeps part of its offset: one halving (0.2) already unfolds.
        assert!(
            (repaired[12] - offsets[12] * 0.5).length() < 1e-6,
            "{:?}",
            repaired[12]
        );
        assert_eq!(report.rounds, 1);
        assert_eq!(report.vertices_moved, 1);
    }

    #[test]
    fn without_rounds_the_corners_go_back_to_the_start() {
        let (grid, offsets) = folded();
        let start = vec![Vec3::ZERO; grid.num_vertices()];
        let (repaired, report) = unfold(&grid, &start, &offsets, 0).unwrap();
        assert_eq!(repaired[12], Vec3::ZERO);
        assert_eq!((report.flipped_after, report.rounds), (0, 0));
        assert!(unfold(&grid, &start[1..], &offsets, 2).is_err());
        assert!(unfold(&grid, &start, &offsets[1..], 2).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// Random in-plane jitter (large enough to fold): no face stays flipped when the
        /// start has none, and every vertex ends on the segment from its start to its offset.
        #[test]
        fn random_folds_are_repaired(
            jitter in prop::collection::vec((-0.4f32..0.4, -0.4f32..0.4, -0.05f32..0.05), 36),
            rounds in 0usize..6,
        ) {
            let grid = grid_plane(6, 1.0);
            let offsets: Vec<Vec3> = jitter.iter().map(|&(x, y, z)| Vec3::new(x, y, z) * 0.5).collect();
            let start = vec![Vec3::ZERO; grid.num_vertices()];
            let (repaired, report) = unfold(&grid, &start, &offsets, rounds).unwrap();
            prop_assert_eq!(report.flipped_after, 0);
            prop_assert_eq!(report.flipped_before, flipped_faces(&grid, &offsets).unwrap().len());
            prop_assert!(report.rounds <= rounds);
            for (a, b) in repaired.iter().zip(&offsets) {
                // a = t · b with t in [0, 1] (t a power of two, or 0).
                let t = if b.length() > 0.0 { a.dot(*b) / b.length_squared() } else { 0.0 };
                prop_assert!((-1e-6..=1.0 + 1e-6).contains(&t));
                prop_assert!((*a - *b * t).length() < 1e-5);
            }
        }
    }
}
