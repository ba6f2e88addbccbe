//! The Modified Butterfly edge stencils (Zorin, Schröder & Sweldens 1996).
//!
//! Every new vertex sits on an edge `(a, b)` of the coarse mesh and is an affine combination
//! of coarse vertices (weights sum to one, so the scheme commutes with affine maps and
//! reproduces linear functions wherever the stencil sees a regular neighbourhood):
//!
//! * **interior edge, both endpoints interior with valence 6** — the regular 10-point
//!   stencil with tension `w`: `a, b: ½ − w`, the two opposite vertices `c, d: ⅛ + 2w`, the
//!   four wing vertices `−1/16 − w`, the two far vertices continuing the edge `w`. Zorin et
//!   al. take `w = 0`, which is the original Butterfly of Dyn, Levin & Gregory (1990) with
//!   their tension 1/16: `½, ⅛, −1/16` on 8 points.
//! * **interior edge, one endpoint extraordinary** (interior, valence `k ≠ 6`) — that
//!   endpoint's rule: centre `¾`, ring vertex `j` (counted from the other endpoint) `s_j`,
//!   see [`zorin_ring_weights`].
//! * **interior edge, both endpoints extraordinary** — the average of both endpoints' rules.
//! * **boundary edge** — the 4-point curve rule along the boundary loop,
//!   `(−1/16, 9/16, 9/16, −1/16)` (Dyn, Levin & Gregory 1987), so a boundary only ever
//!   depends on boundary vertices and two meshes sharing a boundary stay glued.
//! * **interior edge with an endpoint on the boundary** — the 8-point Butterfly
//!   (`½, ⅛, −1/16`), where a wing vertex that would lie across a boundary edge `(x, y)` of
//!   the face `(x, y, z)` is replaced by its reflection `x + y − z` (a "ghost" vertex, the
//!   parallelogram completion). This follows vcg/MeshLab's `MidPointButterfly2`, which falls
//!   back to the plain Butterfly as soon as an endpoint is on the border (a boundary vertex
//!   has no complete one-ring, so Zorin's extraordinary rule is not defined there). vcg fills
//!   the missing wing with a vertex of the face itself; the reflected ghost is used instead
//!   because it keeps the weights affine *and* reproduces linear functions, so a planar
//!   patch stays planar right up to the boundary. Zorin's own boundary rules (thesis, 1998)
//!   distinguish corner/crease types and are not needed for open, smooth boundaries such as
//!   FLAME's neck.
//!
//! Interior vertices of valence below 3 (two faces glued along a full triangle) have no
//! extraordinary rule and also use the ghost Butterfly.

use super::connectivity::{HalfEdges, NONE};

/// Tension `w` of the regular 10-point stencil; Zorin et al. (1996) use `w = 0`.
pub const REGULAR_TENSION: f64 = 0.0;

/// Weights `s_0 … s_{k−1}` of the Modified Butterfly rule at an interior vertex of valence
/// `k ≥ 3`, for its ring counted from the other endpoint of the edge (`s_0`). The centre
/// vertex takes `¾`, so `Σ s_j = ¼`.
///
/// * `k = 3`: `5/12, −1/12, −1/12`;
/// * `k = 4`: `3/8, 0, −1/8, 0`;
/// * `k ≥ 5`: `s_j = (¼ + cos(2πj/k) + ½ cos(4πj/k)) / k`.
///
/// Zorin, Schröder & Sweldens, "Interpolating subdivision for meshes with arbitrary
/// topology", SIGGRAPH 1996, §4.
pub fn zorin_ring_weights(k: usize) -> Vec<f64> {
    match k {
        0..=2 => Vec::new(),
        3 => vec![5.0 / 12.0, -1.0 / 12.0, -1.0 / 12.0],
        4 => vec![3.0 / 8.0, 0.0, -1.0 / 8.0, 0.0],
        _ => {
            let kf = k as f64;
            (0..k)
                .map(|j| {
                    let t = 2.0 * std::f64::consts::PI * j as f64 / kf;
                    (0.25 + t.cos() + 0.5 * (2.0 * t).cos()) / kf
                })
                .collect()
        }
    }
}

/// Scratch buffers reused across the edges one worker evaluates.
#[derive(Default)]
pub(crate) struct Scratch {
    ring_a: Vec<u32>,
    ring_b: Vec<u32>,
}

/// Push the stencil `(coarse vertex, weight)` of the new vertex on edge `e` onto `out`
/// (entries may repeat; the caller merges them).
pub(crate) fn edge_stencil(
    he: &HalfEdges,
    e: usize,
    scratch: &mut Scratch,
    out: &mut Vec<(u32, f64)>,
) {
    let h = he.edge_half[e];
    let t = he.twin[h as usize];
    let (a, b) = (he.orig(h), he.dest(h));
    if t == NONE {
        // 4-point rule along the boundary loop (the loop is oriented with faces on the left,
        // and h runs a→b in its face, so a's predecessor and b's successor are the outer taps).
        out.extend([
            (he.bnd_prev[a as usize], -1.0 / 16.0),
            (a, 9.0 / 16.0),
            (b, 9.0 / 16.0),
            (he.bnd_next[b as usize], -1.0 / 16.0),
        ]);
        return;
    }
    let interior = |v: u32| !he.on_boundary[v as usize] && he.valence[v as usize] >= 3;
    if !(interior(a) && interior(b)) {
        ghost_butterfly(he, h, t, out);
        return;
    }
    let (ka, kb) = (he.valence[a as usize], he.valence[b as usize]);
    match (ka == 6, kb == 6) {
        (true, true) => regular_ten_point(he, h, t, scratch, out),
        (false, true) => extraordinary(he, h, 1.0, &mut scratch.ring_a, out),
        (true, false) => extraordinary(he, t, 1.0, &mut scratch.ring_b, out),
        (false, false) => {
            extraordinary(he, h, 0.5, &mut scratch.ring_a, out);
            extraordinary(he, t, 0.5, &mut scratch.ring_b, out);
        }
    }
}

/// The regular 10-point stencil on edge `h = a→b`, `t = b→a`, both endpoints of valence 6.
fn regular_ten_point(
    he: &HalfEdges,
    h: u32,
    t: u32,
    scratch: &mut Scratch,
    out: &mut Vec<(u32, f64)>,
) {
    let w = REGULAR_TENSION;
    he.ring_from(h, &mut scratch.ring_a);
    he.ring_from(t, &mut scratch.ring_b);
    let (ra, rb) = (&scratch.ring_a, &scratch.ring_b);
    // ra = [b, c, wing, far, wing, d] counter-clockwise around a; likewise rb around b.
    out.extend([
        (he.orig(h), 0.5 - w),
        (he.dest(h), 0.5 - w),
        (ra[1], 0.125 + 2.0 * w),
        (ra[5], 0.125 + 2.0 * w),
        (ra[2], -1.0 / 16.0 - w),
        (ra[4], -1.0 / 16.0 - w),
        (rb[2], -1.0 / 16.0 - w),
        (rb[4], -1.0 / 16.0 - w),
    ]);
    if w != 0.0 {
        out.extend([(ra[3], w), (rb[3], w)]);
    }
}

/// `scale` × Zorin's rule at the origin of `h` (interior, valence ≥ 3), ring counted from
/// `dest(h)`.
fn extraordinary(
    he: &HalfEdges,
    h: u32,
    scale: f64,
    ring: &mut Vec<u32>,
    out: &mut Vec<(u32, f64)>,
) {
    he.ring_from(h, ring);
    out.push((he.orig(h), 0.75 * scale));
    let s = zorin_ring_weights(ring.len());
    out.extend(ring.iter().zip(s).map(|(&v, sj)| (v, sj * scale)));
}

/// The 8-point Butterfly on interior edge `h = a→b`, `t = b→a`, with reflected ghosts for
/// wing vertices across boundary edges.
fn ghost_butterfly(he: &HalfEdges, h: u32, t: u32, out: &mut Vec<(u32, f64)>) {
    out.extend([
        (he.orig(h), 0.5),
        (he.dest(h), 0.5),
        (he.opposite(h), 0.125),
        (he.opposite(t), 0.125),
    ]);
    // The four edges of the two faces other than (a, b); each one's far vertex is a wing.
    for g in [
        HalfEdges::next(h),
        HalfEdges::prev(h),
        HalfEdges::next(t),
        HalfEdges::prev(t),
    ] {
        let across = he.twin[g as usize];
        if across != NONE {
            out.push((he.opposite(across), -1.0 / 16.0));
        } else {
            // Ghost x + y − z across boundary edge g = x→y of face (x, y, z).
            out.extend([
                (he.orig(g), -1.0 / 16.0),
                (he.dest(g), -1.0 / 16.0),
                (he.opposite(g), 1.0 / 16.0),
            ]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_weights_sum_to_a_quarter() {
        for k in 3..=12 {
            let s: f64 = zorin_ring_weights(k).iter().sum();
            assert!((s - 0.25).abs() < 1e-12, "k={k}: {s}");
        }
    }

    #[test]
    fn valence_six_rule_is_symmetric_and_matches_the_closed_form() {
        let s = zorin_ring_weights(6);
        let expect = [
            7.0 / 24.0,
            1.0 / 12.0,
            -1.0 / 12.0,
            -1.0 / 24.0,
            -1.0 / 12.0,
            1.0 / 12.0,
        ];
        for (a, b) in s.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn valence_five_matches_vcg_table() {
        // vcg's MidPointButterfly2 tabulates k = 5 as .35, .0309…, −.0809…, −.0809…, .0309….
        let s = zorin_ring_weights(5);
        let vcg = [
            0.35,
            0.03090169945,
            -0.08090169945,
            -0.08090169945,
            0.03090169945,
        ];
        for (a, b) in s.iter().zip(vcg) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }
}
