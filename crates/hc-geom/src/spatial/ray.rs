//! Ray–triangle intersection (Möller & Trumbore 1997).

use glam::Vec3;

/// Where the ray `origin + t·dir` crosses triangle `abc`, as `(t, [wa, wb, wc])`, for
/// `t_min ≤ t ≤ t_max`; `None` when it misses, is parallel to the plane, or the triangle
/// is degenerate. Both sides of the triangle count (no back-face culling).
///
/// Möller–Trumbore: with `e1 = b − a`, `e2 = c − a`, `s = origin − a`, `h = dir × e2`,
/// `det = e1·h`, the barycentrics are `wb = s·h / det`, `wc = dir·(s × e1) / det`,
/// `wa = 1 − wb − wc` and `t = e2·(s × e1) / det`. Computed in `f64` so rays grazing a
/// shared edge hit one of its two triangles instead of slipping between them.
/// `t` is in units of `dir` (which need not be unit length).
pub fn ray_triangle_intersect(
    origin: Vec3,
    dir: Vec3,
    a: Vec3,
    b: Vec3,
    c: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<(f32, [f32; 3])> {
    let (o, d) = (origin.as_dvec3(), dir.as_dvec3());
    let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    let e1 = b - a;
    let e2 = c - a;
    let h = d.cross(e2);
    let det = e1.dot(h);
    // Parallel ray or zero-area triangle: |det| relative to the vectors' sizes.
    let scale = e1.length() * e2.length() * d.length();
    if !(det.abs() > 1e-12 * scale) {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let wb = s.dot(h) * inv;
    if !(0.0..=1.0).contains(&wb) {
        return None;
    }
    let q = s.cross(e1);
    let wc = d.dot(q) * inv;
    if wc < 0.0 || wb + wc > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    if t < t_min as f64 || t > t_max as f64 {
        return None;
    }
    let t = t as f32;
    // The f32 rounding of t may step just outside the range; keep the contract.
    if t < t_min || t > t_max {
        return None;
    }
    Some((t, [(1.0 - wb - wc) as f32, wb as f32, wc as f32]))
}
