//! Every reader on random bytes and on corrupted valid files (truncated, bytes flipped,
//! garbage spliced in): each call returns `Ok` or `Err`, never panics (a panic fails the
//! proptest case). Cases are few and files small so the whole file runs in seconds.

use std::path::Path;

use glam::{Vec2, Vec3};
use hc_geom::TriMesh;
use hc_geom::io::{
    Image, Npz, NpzValue, PlyEncoding, read_mesh, read_npy_f32, read_npy_f64, read_obj, read_ply,
    read_png, read_point_cloud, write_npy, write_npz, write_obj, write_ply, write_png,
};
use ndarray::{ArrayD, IxDyn};
use proptest::prelude::*;

/// A small valid mesh with UVs: a 3x3 grid of quads split into triangles.
fn grid() -> TriMesh {
    let n = 4u32;
    let positions = (0..n * n)
        .map(|i| Vec3::new((i % n) as f32, (i / n) as f32 * 0.5, 0.1))
        .collect();
    let mut faces = Vec::new();
    for y in 0..n - 1 {
        for x in 0..n - 1 {
            let v = y * n + x;
            faces.push([v, v + 1, v + n + 1]);
            faces.push([v, v + n + 1, v + n]);
        }
    }
    let uvs = faces
        .iter()
        .map(|f: &[u32; 3]| f.map(|v| Vec2::new((v % n) as f32 / 3.0, (v / n) as f32 / 3.0)))
        .collect();
    TriMesh::new(positions, faces, Some(uvs)).unwrap()
}

/// Every format's valid file, as `(file name, bytes)`.
fn valid_files() -> Vec<(&'static str, Vec<u8>)> {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mesh = grid();
    write_obj(d.join("m.obj"), &mesh).unwrap();
    write_ply(d.join("a.ply"), &mesh, PlyEncoding::Ascii).unwrap();
    write_ply(d.join("le.ply"), &mesh, PlyEncoding::BinaryLittleEndian).unwrap();
    write_ply(d.join("be.ply"), &mesh, PlyEncoding::BinaryBigEndian).unwrap();
    let a = ArrayD::from_shape_fn(IxDyn(&[3, 4]), |i| i[0] as f64 - i[1] as f64 * 0.25);
    write_npy(d.join("a.npy"), &a).unwrap();
    write_npz(
        d.join("a.npz"),
        &[
            ("x", NpzValue::F64(a.clone())),
            ("f", NpzValue::U32(ArrayD::from_elem(IxDyn(&[2, 3]), 1))),
        ],
    )
    .unwrap();
    let data = (0..6 * 4 * 3).map(|i| (i * 37 % 256) as u16).collect();
    write_png(d.join("a.png"), &Image::new(6, 4, 3, 8, data).unwrap()).unwrap();
    let data16 = (0..3 * 2 * 2).map(|i| (i * 9973 % 65536) as u16).collect();
    write_png(d.join("b.png"), &Image::new(3, 2, 2, 16, data16).unwrap()).unwrap();
    [
        "m.obj", "a.ply", "le.ply", "be.ply", "a.npy", "a.npz", "a.png", "b.png",
    ]
    .into_iter()
    .map(|n| (n, std::fs::read(d.join(n)).unwrap()))
    .collect()
}

/// Run every reader that applies to `name`'s extension on `bytes`; results are dropped,
/// only panics matter.
fn read_all(name: &str, bytes: &[u8]) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    let p: &Path = &path;
    match p.extension().and_then(|e| e.to_str()) {
        Some("obj") => {
            let _ = read_obj(p);
            let _ = read_point_cloud(p);
        }
        Some("ply") => {
            let _ = read_ply(p);
            let _ = read_mesh(p);
            let _ = read_point_cloud(p);
        }
        Some("npy") => {
            let _ = read_npy_f32(p);
            let _ = read_npy_f64(p);
        }
        Some("npz") => {
            if let Ok(mut npz) = Npz::open(p) {
                for name in npz.names().to_vec() {
                    let _ = npz.f32(&name);
                    let _ = npz.f64(&name);
                    let _ = npz.i64(&name);
                }
            }
        }
        Some("png") => {
            let _ = read_png(p);
        }
        _ => unreachable!(),
    }
}

#[derive(Debug, Clone)]
enum Corruption {
    Truncate(prop::sample::Index),
    Flip(Vec<(prop::sample::Index, u8)>),
    Splice(prop::sample::Index, Vec<u8>),
}

fn corruption() -> impl Strategy<Value = Corruption> {
    prop_oneof![
        any::<prop::sample::Index>().prop_map(Corruption::Truncate),
        prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..8)
            .prop_map(Corruption::Flip),
        (
            any::<prop::sample::Index>(),
            prop::collection::vec(any::<u8>(), 1..64)
        )
            .prop_map(|(i, g)| Corruption::Splice(i, g)),
    ]
}

fn corrupt(bytes: &[u8], c: &Corruption) -> Vec<u8> {
    let mut out = bytes.to_vec();
    match c {
        Corruption::Truncate(i) => out.truncate(i.index(bytes.len())),
        Corruption::Flip(flips) => {
            for (i, x) in flips {
                let k = i.index(out.len());
                out[k] ^= x;
            }
        }
        Corruption::Splice(i, garbage) => {
            let k = i.index(out.len());
            out.splice(k..k, garbage.iter().copied());
        }
    }
    out
}

/// Cases per property: 64 by default (seconds in a debug build); set `HC_FUZZ_CASES` for a
/// longer run.
fn fuzz_cases() -> u32 {
    std::env::var("HC_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(64)
}

const NAMES: [&str; 8] = [
    "m.obj", "a.ply", "le.ply", "be.ply", "a.npy", "a.npz", "a.png", "b.png",
];

proptest! {
    #![proptest_config(ProptestConfig {
        cases: fuzz_cases(),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        for name in NAMES {
            read_all(name, &bytes);
        }
    }

    /// Random bytes behind a format's magic, so parsing gets past the first check.
    #[test]
    fn random_bytes_after_magic_never_panic(tail in prop::collection::vec(any::<u8>(), 0..256)) {
        let magics: [(&str, &[u8]); 6] = [
            ("m.obj", b"v 0 0 0\nf "),
            ("a.ply", b"ply\nformat ascii 1.0\nelement vertex 3\n"),
            (
                "le.ply",
                b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
                  property float y\nproperty float z\nelement face 1\n\
                  property list uchar int vertex_indices\nend_header\n",
            ),
            ("a.npy", b"\x93NUMPY\x01\x00"),
            ("a.npz", b"PK\x03\x04"),
            ("a.png", b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR"),
        ];
        for (name, magic) in magics {
            let mut bytes = magic.to_vec();
            bytes.extend(&tail);
            read_all(name, &bytes);
        }
    }

    #[test]
    fn corrupted_valid_files_never_panic(c in corruption()) {
        for (name, bytes) in valid_files_cached() {
            read_all(name, &corrupt(bytes, &c));
        }
    }
}

fn valid_files_cached() -> &'static [(&'static str, Vec<u8>)] {
    static FILES: std::sync::OnceLock<Vec<(&'static str, Vec<u8>)>> = std::sync::OnceLock::new();
    FILES.get_or_init(valid_files)
}

#[test]
fn valid_files_read_back() {
    // The corpus the corruption test starts from is itself valid (else it tests nothing).
    for (name, bytes) in valid_files_cached() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let ok = match p.extension().and_then(|e| e.to_str()).unwrap() {
            "obj" | "ply" => read_mesh(&p).map(|m| m == grid()).unwrap(),
            "npy" => read_npy_f64(&p).unwrap().shape() == [3, 4],
            "npz" => Npz::open(&p).unwrap().i64("f").unwrap().shape() == [2, 3],
            _ => read_png(&p).is_ok(),
        };
        assert!(ok, "{name}");
    }
}
