//! Closest point on a triangle (Ericson, *Real-Time Collision Detection*, §5.1.5).

use glam::{DVec3, Vec3};

/// The point of triangle `abc` closest to `p`, and its barycentric coordinates
/// `[wa, wb, wc]` (`wa + wb + wc = 1`, all `≥ 0`, `point = wa·a + wb·b + wc·c`).
///
/// Ericson's Voronoi-region walk (RTCD §5.1.5): the dot products `d1..d6` of the edge
/// vectors with `p − a`, `p − b`, `p − c` decide whether `p` projects onto a vertex, an
/// edge (then the edge parameter is a ratio of two of them) or the interior (then the
/// barycentrics are ratios of the signed sub-areas `va, vb, vc`, whose sum is `‖(b−a)×(c−a)‖²`).
///
/// Computed in `f64` (the inputs are exact there) so that thin triangles and far queries
/// do not flip a region test. A degenerate triangle (zero area: repeated or collinear
/// corners, where the interior ratios are 0/0) is treated as its three edges: the answer
/// is the closest point on the closest edge, never NaN.
pub fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, [f32; 3]) {
    let (p, a, b, c) = (p.as_dvec3(), a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    let (point, bary) = if is_degenerate(a, b, c) {
        closest_on_edges(p, a, b, c)
    } else {
        ericson(p, a, b, c)
    };
    (point.as_vec3(), bary.map(|w| w as f32))
}

/// Squared distance from `p` to triangle `abc` (see [`closest_point_on_triangle`]).
pub fn point_triangle_dist2(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> f32 {
    let (q, _) = closest_point_on_triangle(p, a, b, c);
    (q - p).length_squared()
}

/// Zero area up to rounding: `‖ab × ac‖² ≤ 1e-14·‖ab‖²‖ac‖²` (a sine of the corner angle
/// below 1e-7, under f32 resolution), or a repeated corner.
fn is_degenerate(a: DVec3, b: DVec3, c: DVec3) -> bool {
    let (ab, ac) = (b - a, c - a);
    let n2 = ab.cross(ac).length_squared();
    // `!(x > y)` so that a NaN (impossible for finite inputs) also counts as degenerate.
    !(n2 > 1e-14 * ab.length_squared() * ac.length_squared())
}

/// Ericson's region walk for a non-degenerate triangle (RTCD p. 141).
fn ericson(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]); // vertex region a
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]); // vertex region b
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3); // edge ab; d1 − d3 = ‖ab‖² > 0
        return (a + v * ab, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]); // vertex region c
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6); // edge ac; d2 − d6 = ‖ac‖² > 0
        return (a + w * ac, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6)); // edge bc
        return (b + w * (c - b), [0.0, 1.0 - w, w]);
    }
    // Interior: va + vb + vc = ‖ab × ac‖² > 0 for a non-degenerate triangle.
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

/// Closest point on segment `ab`: `t = clamp((p − a)·(b − a) / ‖b − a‖², 0, 1)`, `t = 0`
/// for a zero-length segment.
fn closest_on_segment(p: DVec3, a: DVec3, b: DVec3) -> (DVec3, f64) {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + t * ab, t)
}

/// The closest point on the three edges of a degenerate triangle.
fn closest_on_edges(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let (q_ab, t_ab) = closest_on_segment(p, a, b);
    let (q_bc, t_bc) = closest_on_segment(p, b, c);
    let (q_ca, t_ca) = closest_on_segment(p, c, a);
    let candidates = [
        (q_ab, [1.0 - t_ab, t_ab, 0.0]),
        (q_bc, [0.0, 1.0 - t_bc, t_bc]),
        (q_ca, [t_ca, 0.0, 1.0 - t_ca]),
    ];
    let mut best = candidates[0];
    for cand in &candidates[1..] {
        if (cand.0 - p).length_squared() < (best.0 - p).length_squared() {
            best = *cand;
        }
    }
    best
}
