//! The analytic head surface behind the procedural model.
//!
//! The skin is a *cylindrical graph*: at height `y` and azimuth `φ` (0 = the face, +π/2 =
//! the subject's left, +x) the surface is at horizontal distance `ρ(y, φ) > 0` from the
//! vertical axis, for `y` between the crown and the bottom of the neck, where `ρ → 0`.
//! Sampled on rings of constant height (a rings × segments grid plus two poles) this is
//! watertight and free of self-intersections for *any* positive `ρ`: every triangle lies
//! in the slab between two ring heights and the wedge between two azimuths, and within one
//! slab × wedge cell the two triangles of a quad are graphs over (y, φ) on either side of
//! their shared diagonal.
//!
//! `ρ` is a smooth union (p-norm, p = 10) of three profiles — cranium (ellipsoidal
//! cross-sections), lower face/jaw, neck (a cylinder with a domed cap) — plus additive
//! bumps with compact polynomial kernels for nose, alae, brow ridge, eye sockets, cheek
//! bones, lips, chin and ears. Identity knobs ([`IdentityKnobs`]) change those profiles
//! and bumps; the model's identity basis is their linearisation at zero. Expression
//! fields ([`expression_field`]) are vector displacements with the same kernels.
//! Coordinates are local (metres, y up, z forward, x to the subject's left); the model
//! adds [`OFFSET`] to place the eyes near FLAME's.

use glam::DVec3;

/// Local → model coordinates (FLAME-like: eyes at y ≈ 0.056).
pub const OFFSET: DVec3 = DVec3::new(0.0, 0.044, 0.0);
/// Height of the crown pole (local).
pub const Y_TOP: f64 = 0.115;
/// Height of the bottom pole of the neck cap (local).
pub const Y_BOTTOM: f64 = -0.2;
/// Eyeball radius (metres).
pub const EYEBALL_RADIUS: f64 = 0.011;
/// Gap between the eyeball and the bottom of its socket.
const EYEBALL_GAP: f64 = 0.004;
/// Frontal x and height of the eye centres (local).
pub const EYE_X: f64 = 0.032;
pub const EYE_Y: f64 = 0.012;

/// Number of identity knobs.
pub const NUM_IDENTITY: usize = 16;
/// Number of expression fields.
pub const NUM_EXPRESSION: usize = 10;

/// Names of the identity knobs (one standard deviation per unit).
pub const IDENTITY_NAMES: [&str; NUM_IDENTITY] = [
    "head_width",
    "head_length",
    "crown_height",
    "jaw_width",
    "jaw_length",
    "chin",
    "nose_length",
    "nose_width",
    "brow_ridge",
    "cheekbones",
    "eye_depth",
    "ear_size",
    "ear_protrusion",
    "neck_thickness",
    "lip_fullness",
    "occiput",
];

/// Names of the expression fields.
pub const EXPRESSION_NAMES: [&str; NUM_EXPRESSION] = [
    "smile",
    "pucker",
    "brow_raise",
    "brow_furrow",
    "cheek_puff",
    "lip_stretch",
    "squint",
    "nose_wrinkle",
    "lip_press",
    "smirk_left",
];

/// Identity knob values (one standard deviation per unit), `[NUM_IDENTITY]`.
pub type IdentityKnobs = [f64; NUM_IDENTITY];

/// `smoothstep` from `e0` (0) to `e1` (1); `e0 > e1` gives a falling step.
pub fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The C² compact kernel `(1 − q²)³` for `q² < 1`, else 0.
pub fn kernel(q2: f64) -> f64 {
    if q2 < 1.0 {
        let t = 1.0 - q2;
        t * t * t
    } else {
        0.0
    }
}

/// `q²` of an axis-aligned ellipse of half-widths `(sx, sy)` around `(x0, y0)`.
pub fn q2(x: f64, y: f64, x0: f64, y0: f64, sx: f64, sy: f64) -> f64 {
    ((x - x0) / sx).powi(2) + ((y - y0) / sy).powi(2)
}

/// Distance from the axis to an ellipse with half-width `aw` (x) and half-depths `af`
/// (front, z > 0) and `ab` (back) in direction `φ` (C¹ at φ = ±π/2).
fn ellipse_rho(phi: f64, aw: f64, af: f64, ab: f64) -> f64 {
    let (s, c) = phi.sin_cos();
    let ad = if c >= 0.0 { af } else { ab };
    if aw <= 0.0 || ad <= 0.0 {
        return 0.0;
    }
    1.0 / ((s / aw).powi(2) + (c / ad).powi(2)).sqrt()
}

fn half_ellipse(y: f64, yc: f64, half: f64) -> f64 {
    (1.0 - ((y - yc) / half).powi(2)).max(0.0).sqrt()
}

/// The base profile (cranium ∪ jaw ∪ neck, no bumps) at `(y, φ)`.
pub fn base_rho(y: f64, phi: f64, k: &IdentityKnobs) -> f64 {
    // Cranium: ellipsoidal sections, widest at y = 0 (the crown knob acts in `warp_y`).
    let e = half_ellipse(y, 0.0, Y_TOP);
    let occ =
        0.006 * k[15] * kernel(q2(y, 0.0, 0.0, 0.0, 0.07, 1.0)) * smoothstep(0.0, -0.6, phi.cos());
    let cranium = e * ellipse_rho(
        phi,
        0.076 * (1.0 + 0.045 * k[0]),
        0.092 * (1.0 + 0.04 * k[1]),
        0.102 * (1.0 + 0.04 * k[1]),
    ) + occ * e;
    // Lower face and jaw: an ellipsoid from the cheeks down to the chin.
    let ej = half_ellipse(y, -0.035, 0.075);
    let jaw = ej
        * ellipse_rho(
            phi,
            0.062 * (1.0 + 0.07 * k[3]) * (1.0 + 0.045 * k[0]),
            0.094 * (1.0 + 0.05 * k[4]),
            0.05,
        );
    // Neck: a cylinder fading out inside the head, with a domed cap at the bottom.
    let cap_start = Y_BOTTOM + 0.015;
    let cap = if y < cap_start {
        half_ellipse(y, cap_start, cap_start - Y_BOTTOM)
    } else {
        1.0
    };
    let fade = 1.0 - smoothstep(-0.03, 0.06, y);
    let nk = 1.0 + 0.08 * k[13];
    let neck = cap * fade * ellipse_rho(phi, 0.056 * nk, 0.05 * nk, 0.06 * nk);
    let p = 10.0;
    (cranium.powf(p) + jaw.powf(p) + neck.powf(p)).powf(1.0 / p)
}

/// Additive bumps (metres) at frontal coordinate `x` (= ρ₀ sin φ), height `y`, azimuth
/// `φ`, on the base radius `rho0`.
fn bumps(y: f64, phi: f64, rho0: f64, k: &IdentityKnobs) -> f64 {
    let (s, c) = phi.sin_cos();
    let x = rho0 * s;
    let front = smoothstep(0.1, 0.45, c);
    let mut d = 0.0;
    // Nose: a ridge from the bridge to the tip, wider at the bottom, with alae.
    let down = smoothstep(0.02, -0.022, y);
    let under = smoothstep(-0.036, -0.024, y);
    let width = (0.011 + 0.008 * down) * (1.0 + 0.15 * k[7]);
    let across = (1.0 - (x / width).powi(2)).max(0.0);
    d += (0.024 + 0.005 * k[6]) * down.powf(1.3) * under * across.powi(3);
    for side in [-1.0, 1.0] {
        d += 0.007 * kernel(q2(x, y, side * 0.015, -0.029, 0.008, 0.007));
    }
    // Eye sockets, brow ridge, cheek bones.
    for side in [-1.0, 1.0] {
        d -= (0.018 + 0.002 * k[10]) * kernel(q2(x, y, side * EYE_X, EYE_Y, 0.038, 0.03));
        d += (0.006 + 0.002 * k[8]) * kernel(q2(x, y, side * 0.03, 0.033, 0.032, 0.011));
        d += (0.005 + 0.003 * k[9]) * kernel(q2(x, y, side * 0.05, -0.01, 0.02, 0.018));
    }
    // Lips and chin.
    let lips = 1.0 + 0.25 * k[14];
    d += 0.006 * lips * kernel(q2(x, y, 0.0, -0.045, 0.026, 0.008));
    d += 0.006 * lips * kernel(q2(x, y, 0.0, -0.058, 0.022, 0.008));
    d -= 0.002 * kernel(q2(x, y, 0.0, -0.0515, 0.026, 0.004));
    d += (0.007 + 0.004 * k[5]) * kernel(q2(x, y, 0.0, -0.088, 0.022, 0.014));
    let mut total = front * d;
    // Ears: a rounded flap on each side (side coordinate z = ρ₀ cos φ).
    let z = rho0 * c;
    let size = 1.0 + 0.1 * k[11];
    let q = q2(z, y, -0.012, -0.014, 0.016 * size, 0.03 * size);
    if q < 1.0 {
        let flap = (1.0 - q * q).powi(2);
        total += (0.02 + 0.005 * k[12]) * flap * smoothstep(0.55, 0.85, s.abs());
    }
    total
}

/// The skin radius `ρ(y, φ)` (local) for identity knobs `k`.
pub fn skin_rho(y: f64, phi: f64, k: &IdentityKnobs) -> f64 {
    let rho0 = base_rho(y, phi, k);
    let r = rho0 + bumps(y, phi, rho0, k);
    // Bumps never push the surface through the axis (the graph needs ρ > 0).
    r.max(0.25 * rho0)
}

/// The vertical warp of the crown knob: local height `y` ↦ `y + 0.01·k₂·smoothstep(0, y_top, y)`
/// (monotone for |k₂| < 7, so rings stay ordered and the surface embedded).
pub fn warp_y(y: f64, k: &IdentityKnobs) -> f64 {
    y + 0.01 * k[2] * smoothstep(0.0, Y_TOP, y)
}

/// The skin point (model coordinates) at local `(y, φ)`.
pub fn skin_point(y: f64, phi: f64, k: &IdentityKnobs) -> DVec3 {
    let r = skin_rho(y, phi, k);
    DVec3::new(r * phi.sin(), warp_y(y, k), r * phi.cos()) + OFFSET
}

/// The azimuth at which the skin's frontal coordinate `ρ sin φ` equals `x` at height `y`
/// (bisection on φ ∈ [0, π/2]; `x` may be negative).
pub fn azimuth_of_frontal_x(x: f64, y: f64, k: &IdentityKnobs) -> f64 {
    let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2);
    let target = x.abs();
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if skin_rho(y, mid, k) * mid.sin() < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi) * x.signum()
}

/// Centre of an eyeball (model coordinates), `side` −1 (right, x < 0) or +1 (left): in
/// front of its socket's deepest point by one radius plus a gap.
pub fn eyeball_centre(side: f64, k: &IdentityKnobs) -> DVec3 {
    let phi = azimuth_of_frontal_x(side * EYE_X, EYE_Y, k);
    let r = skin_rho(EYE_Y, phi, k);
    let dir = DVec3::new(phi.sin(), 0.0, phi.cos());
    DVec3::new(r * phi.sin(), warp_y(EYE_Y, k), r * phi.cos())
        + dir * (EYEBALL_RADIUS + EYEBALL_GAP)
        + OFFSET
}

/// Expression field `e` at a skin point `p` (model coordinates): a displacement in metres
/// for coefficient 1. Zero outside the face.
pub fn expression_field(e: usize, p: DVec3) -> DVec3 {
    let l = p - OFFSET;
    let (x, y) = (l.x, l.y);
    let front = smoothstep(0.01, 0.05, l.z);
    let out = DVec3::new(l.x, 0.0, l.z).normalize_or_zero();
    let sx = x.signum();
    let mouth = |sx_: f64, w: f64, h: f64| kernel(q2(x, y, sx_ * 0.026, -0.051, w, h));
    let v = match e {
        // smile: mouth corners up and back, cheeks up
        0 => {
            DVec3::new(0.002 * sx, 0.006, -0.002) * mouth(sx, 0.018, 0.014)
                + DVec3::new(0.0, 0.003, 0.001) * kernel(q2(x, y, sx * 0.042, -0.025, 0.02, 0.018))
        }
        // pucker: lips forward and together
        1 => DVec3::new(-0.2 * x, 0.0, 0.006) * kernel(q2(x, y, 0.0, -0.051, 0.034, 0.018)),
        // brow raise
        2 => DVec3::new(0.0, 0.006, 0.0) * kernel(q2(x, y, sx * 0.03, 0.032, 0.035, 0.02)),
        // brow furrow: inner brows down and together
        3 => {
            DVec3::new(-0.003 * sx, -0.003, 0.001)
                * kernel(q2(x, y, sx * 0.014, 0.027, 0.016, 0.012))
        }
        // cheek puff
        4 => out * 0.006 * kernel(q2(x, y, sx * 0.042, -0.04, 0.022, 0.022)),
        // lip stretch: corners sideways
        5 => DVec3::new(0.006 * sx, -0.001, -0.002) * mouth(sx, 0.02, 0.015),
        // squint: lower lids and cheeks up
        6 => DVec3::new(0.0, 0.003, 0.001) * kernel(q2(x, y, sx * EYE_X, -0.002, 0.02, 0.012)),
        // nose wrinkle
        7 => DVec3::new(0.0, 0.003, -0.002) * kernel(q2(x, y, 0.0, 0.006, 0.02, 0.015)),
        // lip press: upper lip down, lower lip up
        8 => {
            DVec3::new(0.0, -0.002, -0.002) * kernel(q2(x, y, 0.0, -0.045, 0.026, 0.008))
                + DVec3::new(0.0, 0.002, -0.002) * kernel(q2(x, y, 0.0, -0.058, 0.022, 0.008))
        }
        // left smirk
        9 => DVec3::new(0.002, 0.006, -0.002) * mouth(1.0, 0.018, 0.014),
        _ => DVec3::ZERO,
    };
    v * front
}
