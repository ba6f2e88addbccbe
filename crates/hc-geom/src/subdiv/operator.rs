//! The subdivision as a linear map: coarse vertex values → fine vertex values.
//!
//! Butterfly is linear in the vertex positions for a fixed connectivity, so the whole
//! subdivision (all levels or iterations) is one sparse matrix `S` `[V', V]` with
//! `x_fine = S x_coarse`. Keeping `S` lets any per-vertex attribute, or any deformed mesh of
//! the same topology (another FLAME identity or expression), be subdivided again without
//! recomputing stencils — and, as a gather/scatter-add graph, inside autodiff.
//!
//! Note: the adaptive mode chooses which edges to split from the *input* geometry; `S`
//! replays those choices, so applying it to a deformed mesh reproduces the same topology,
//! not what a fresh adaptive run on the deformed mesh would pick.

use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::csr::Csr;
use crate::error::{GeomError, Result};
use crate::mesh::VertexRegions;

/// The vertices one refinement step added: numbers `first_new .. first_new + parents.len()`,
/// each on the edge `parents[i]` (indices into the step's input mesh).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefinementStep {
    /// Number of vertices before the step; the new ones follow.
    pub first_new: u32,
    /// `[S]` the edge `[lo, hi]` each new vertex was inserted on.
    pub parents: Vec<[u32; 2]>,
}

/// Sparse rows `(coarse index, weight)` of the composed subdivision map, one row per fine
/// vertex; the first `V` rows are the identity (Butterfly interpolates).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubdivisionOperator {
    num_coarse: usize,
    /// `[V' + 1]` row starts.
    offsets: Vec<usize>,
    /// `[nnz]` coarse vertex of every entry, sorted within a row.
    cols: Vec<u32>,
    /// `[nnz]` weight of every entry; each row sums to one.
    weights: Vec<f32>,
    steps: Vec<RefinementStep>,
}

impl SubdivisionOperator {
    /// Compose step stencils `steps` (each `[S_i]` rows over the vertices before step `i`)
    /// into one map from the `num_coarse` input vertices.
    pub(crate) fn compose(num_coarse: usize, steps: Vec<(Csr, RefinementStep)>) -> Self {
        let mut composed: Option<Csr> = None;
        let mut records = Vec::with_capacity(steps.len());
        let mut n = num_coarse;
        for (stencils, record) in steps {
            let prev = composed.as_ref();
            let n_new = stencils.num_rows();
            let next = Csr::build(
                n + n_new,
                || (),
                |_, r, out| match prev {
                    None if r < n => out.push((r as u32, 1.0)),
                    None => {
                        let (c, w) = stencils.row(r - n);
                        out.extend(c.iter().copied().zip(w.iter().copied()));
                    }
                    Some(p) if r < n => {
                        let (c, w) = p.row(r);
                        out.extend(c.iter().copied().zip(w.iter().copied()));
                    }
                    Some(p) => {
                        let (c, w) = stencils.row(r - n);
                        for (&c, &w) in c.iter().zip(w) {
                            let (pc, pw) = p.row(c as usize);
                            out.extend(pc.iter().zip(pw).map(|(&pc, &pw)| (pc, w * pw)));
                        }
                    }
                },
            );
            composed = Some(next);
            records.push(record);
            n += n_new;
        }
        let csr = composed.unwrap_or_else(|| {
            Csr::build(num_coarse, || (), |_, r, out| out.push((r as u32, 1.0)))
        });
        SubdivisionOperator {
            num_coarse,
            offsets: csr.offsets,
            cols: csr.cols,
            weights: csr.weights.into_iter().map(|w| w as f32).collect(),
            steps: records,
        }
    }

    /// Number of coarse (input) vertices `V`.
    pub fn num_coarse(&self) -> usize {
        self.num_coarse
    }

    /// Number of fine (output) vertices `V'`.
    pub fn num_fine(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.cols.len()
    }

    /// Row `i` (fine vertex `i`) as `(coarse indices, weights)`.
    pub fn row(&self, i: usize) -> (&[u32], &[f32]) {
        let (s, e) = (self.offsets[i], self.offsets[i + 1]);
        (&self.cols[s..e], &self.weights[s..e])
    }

    /// The refinement steps, in order; their vertex numbers nest (step `i`'s output numbers
    /// its first vertices like its input).
    pub fn steps(&self) -> &[RefinementStep] {
        &self.steps
    }

    /// Subdivide positions (or any 3-vector attribute) `[V]` → `[V']`: `x' = S x`.
    pub fn apply(&self, coarse: &[Vec3]) -> Result<Vec<Vec3>> {
        self.check_len(coarse.len(), "apply")?;
        Ok((0..self.num_fine())
            .into_par_iter()
            .map(|i| {
                let (c, w) = self.row(i);
                c.iter()
                    .zip(w)
                    .fold(Vec3::ZERO, |acc, (&c, &w)| acc + coarse[c as usize] * w)
            })
            .collect())
    }

    /// Subdivide an interleaved attribute `[V, channels]` (row-major) → `[V', channels]`.
    pub fn apply_channels(&self, coarse: &[f32], channels: usize) -> Result<Vec<f32>> {
        if channels == 0 || !coarse.len().is_multiple_of(channels) {
            return Err(GeomError::ShapeMismatch(format!(
                "apply_channels: {} values are not a whole number of {channels}-channel rows",
                coarse.len()
            )));
        }
        self.check_len(coarse.len() / channels, "apply_channels")?;
        let mut out = vec![0.0f32; self.num_fine() * channels];
        out.par_chunks_mut(channels)
            .enumerate()
            .for_each(|(i, dst)| {
                let (c, w) = self.row(i);
                for (&c, &w) in c.iter().zip(w) {
                    let src = &coarse[c as usize * channels..(c as usize + 1) * channels];
                    for (d, s) in dst.iter_mut().zip(src) {
                        *d += w * s;
                    }
                }
            });
        Ok(out)
    }

    /// Carry named vertex regions to the fine mesh: a new vertex joins a region when *both*
    /// endpoints of the edge it was inserted on are in it (step by step).
    ///
    /// "Both" keeps regions from growing: a region's fine vertices are exactly those on the
    /// refined sub-mesh spanned by its coarse vertices, so a mask such as "eyeballs fixed"
    /// never leaks one edge-midpoint into the neighbouring skin.
    pub fn carry_regions(&self, regions: &VertexRegions) -> Result<VertexRegions> {
        let mut out = Vec::with_capacity(regions.len());
        for (name, idx) in regions.iter() {
            let mut mask = vec![false; self.num_fine()];
            for &i in idx {
                match mask
                    .get_mut(i as usize)
                    .filter(|_| (i as usize) < self.num_coarse)
                {
                    Some(m) => *m = true,
                    None => {
                        return Err(GeomError::ShapeMismatch(format!(
                            "region `{name}` has vertex {i}, but the coarse mesh has {} \
                             vertices",
                            self.num_coarse
                        )));
                    }
                }
            }
            for step in &self.steps {
                let first = step.first_new as usize;
                for (k, &[a, b]) in step.parents.iter().enumerate() {
                    mask[first + k] = mask[a as usize] && mask[b as usize];
                }
            }
            let fine = (0..mask.len() as u32)
                .filter(|&i| mask[i as usize])
                .collect();
            out.push((name.to_string(), fine));
        }
        VertexRegions::new(out, self.num_fine())
    }

    /// The operator's index and weight arrays for a graph-side application:
    /// `(rows [nnz], cols [nnz], weights [nnz])`.
    pub(crate) fn triplets(&self) -> (Vec<u32>, &[u32], &[f32]) {
        let mut rows = Vec::with_capacity(self.nnz());
        for i in 0..self.num_fine() {
            rows.extend(std::iter::repeat_n(
                i as u32,
                self.offsets[i + 1] - self.offsets[i],
            ));
        }
        (rows, &self.cols, &self.weights)
    }

    pub(crate) fn check_len(&self, n: usize, what: &str) -> Result<()> {
        if n != self.num_coarse {
            return Err(GeomError::ShapeMismatch(format!(
                "{what}: operator maps {} coarse vertices, got {n}",
                self.num_coarse
            )));
        }
        Ok(())
    }
}
