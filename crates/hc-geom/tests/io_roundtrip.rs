//! File IO: exact round trips on constructed data, the real FLAME files (when present),
//! and one hand-written bad file per error class.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use hc_geom::io::{
    Image, Npz, NpzValue, PlyEncoding, PointCloud, read_mesh, read_npy_f32, read_npy_f64, read_obj,
    read_ply, read_png, read_point_cloud, write_mesh, write_npy, write_npz, write_obj, write_ply,
    write_png, write_point_cloud,
};
use hc_geom::{GeomError, TriMesh};
use ndarray::{ArrayD, IxDyn};
use proptest::prelude::*;

const ENCODINGS: [PlyEncoding; 3] = [
    PlyEncoding::Ascii,
    PlyEncoding::BinaryLittleEndian,
    PlyEncoding::BinaryBigEndian,
];

/// Any finite f32, including subnormals, huge values and -0.0 (what shortest round-trip
/// formatting must get exactly right).
fn finite_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        -10.0f32..10.0,
        any::<f32>().prop_filter("finite", |x| x.is_finite()),
    ]
}

fn vec3() -> impl Strategy<Value = Vec3> {
    (finite_f32(), finite_f32(), finite_f32()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn vec2() -> impl Strategy<Value = Vec2> {
    (finite_f32(), finite_f32()).prop_map(|(u, v)| Vec2::new(u, v))
}

/// Random valid meshes: 3..40 vertices, 1..40 faces with distinct corners, with or
/// without face-corner UVs.
fn mesh_strategy() -> impl Strategy<Value = TriMesh> {
    (3usize..40, 1usize..40, any::<bool>()).prop_flat_map(|(nv, nf, with_uv)| {
        let face = (0..nv as u32, 0..nv as u32, 0..nv as u32)
            .prop_filter("distinct", |(a, b, c)| a != b && b != c && a != c)
            .prop_map(|(a, b, c)| [a, b, c]);
        let uvs = prop::collection::vec([vec2(), vec2(), vec2()], nf);
        (
            prop::collection::vec(vec3(), nv),
            prop::collection::vec(face, nf),
            uvs,
        )
            .prop_map(move |(p, f, uv)| TriMesh::new(p, f, with_uv.then_some(uv)).unwrap())
    })
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn obj_round_trip_is_exact(mesh in mesh_strategy()) {
        let dir = tmp();
        let path = dir.path().join("m.obj");
        write_obj(&path, &mesh).unwrap();
        prop_assert_eq!(read_obj(&path).unwrap(), mesh);
    }

    #[test]
    fn ply_round_trip_is_exact_in_every_encoding(mesh in mesh_strategy()) {
        let dir = tmp();
        for enc in ENCODINGS {
            let path = dir.path().join(format!("m_{enc:?}.ply"));
            write_ply(&path, &mesh, enc).unwrap();
            prop_assert_eq!(&read_ply(&path).unwrap(), &mesh, "{:?}", enc);
        }
    }

    #[test]
    fn point_cloud_round_trip_is_exact(
        points in prop::collection::vec(vec3(), 1..30),
        with_normals in any::<bool>(),
    ) {
        let normals = with_normals.then(|| points.iter().map(|p| p.normalize_or_zero()).collect());
        let cloud = PointCloud::new(points, normals).unwrap();
        let dir = tmp();
        for name in ["c.ply", "c.obj"] {
            let path = dir.path().join(name);
            write_point_cloud(&path, &cloud).unwrap();
            prop_assert_eq!(&read_point_cloud(&path).unwrap(), &cloud, "{}", name);
        }
    }
}

/// A unit square of two triangles sharing a seam-free UV layout.
fn square(with_uv: bool) -> TriMesh {
    let p = vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
    let uv = |v: Vec3| Vec2::new(v.x, v.y);
    let faces = vec![[0, 1, 2], [0, 2, 3]];
    let uvs = faces
        .iter()
        .map(|f: &[u32; 3]| f.map(|i| uv(p[i as usize])))
        .collect();
    TriMesh::new(p, faces, with_uv.then_some(uvs)).unwrap()
}

#[test]
fn obj_writer_deduplicates_uvs() {
    let dir = tmp();
    let path = dir.path().join("sq.obj");
    write_obj(&path, &square(true)).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    // 6 corners, 4 distinct UVs.
    assert_eq!(text.lines().filter(|l| l.starts_with("vt ")).count(), 4);
    assert!(
        text.contains("f 1/1 2/2 3/3\n") && text.contains("f 1/1 3/3 4/4\n"),
        "{text}"
    );
    assert_eq!(read_obj(&path).unwrap(), square(true));
}

#[test]
fn obj_reads_groups_normals_and_relative_indices() {
    let dir = tmp();
    let path = dir.path().join("groups.obj");
    // Two objects with their own v/vt blocks, global indices, `v/vt/vn` and negative
    // (relative) corners, comments, materials and smoothing groups.
    let text = "# test\nmtllib x.mtl\no first\nv 0 0 0\nv 1 0 0\nv 1 1 0\n\
                vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nusemtl a\ns 1\nf 1/1/1 2/2/1 3/3/1\n\
                g second\nv 0 1 0\nvt 0 1\nf 1/1/1 3/3/1 -1/-1/1\nf 2/2 3/3 4/4\n";
    std::fs::write(&path, text).unwrap();
    let m = read_obj(&path).unwrap();
    assert_eq!(m.num_vertices(), 4);
    assert_eq!(m.faces(), &[[0, 1, 2], [0, 2, 3], [1, 2, 3]]);
    let uvs = m.corner_uvs().unwrap();
    assert_eq!(uvs[1], [Vec2::ZERO, Vec2::ONE, Vec2::Y]);
    assert_eq!(uvs[2], [Vec2::X, Vec2::ONE, Vec2::Y]);
    // Positions are in file order, not first-use order.
    assert_eq!(m.positions()[3], Vec3::Y);
}

#[test]
fn ply_reads_double_vertices_and_other_index_types() {
    let dir = tmp();
    let path = dir.path().join("d.ply");
    let text = "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\n\
                property double z\nelement face 2\nproperty list uint8 uint16 vertex_index\n\
                property list uchar double texcoord\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\
                3 0 1 2 6 0 0 1 0 1 1\n3 0 2 3 6 0 0 1 1 0 1\n";
    std::fs::write(&path, text).unwrap();
    assert_eq!(read_ply(&path).unwrap(), square(true));
}

#[test]
fn ply_without_faces_is_a_point_cloud_not_a_mesh() {
    let dir = tmp();
    let path = dir.path().join("scan.ply");
    let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
                property float z\nproperty float nx\nproperty float ny\nproperty float nz\n\
                end_header\n1 2 3 0 0 1\n4 5 6 1 0 0\n";
    std::fs::write(&path, text).unwrap();
    let c = read_point_cloud(&path).unwrap();
    assert_eq!(
        c.points,
        vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)]
    );
    assert_eq!(c.normals, Some(vec![Vec3::Z, Vec3::X]));
    assert_format_error(read_ply(&path), &path, "no faces");
}

#[test]
fn mesh_dispatch_by_extension() {
    let dir = tmp();
    for name in ["a.obj", "b.OBJ", "c.ply", "d.Ply"] {
        let path = dir.path().join(name);
        write_mesh(&path, &square(true)).unwrap();
        assert_eq!(read_mesh(&path).unwrap(), square(true), "{name}");
    }
    let path = dir.path().join("e.stl");
    std::fs::write(&path, "solid").unwrap();
    assert_format_error(read_mesh(&path), &path, "unknown mesh extension");
    assert_format_error(
        write_mesh(&path, &square(false)),
        &path,
        "unknown mesh extension",
    );
    assert!(!path.with_extension("").exists());
}

#[test]
fn npy_round_trip_and_f64_files() {
    let dir = tmp();
    let a = ArrayD::from_shape_fn(IxDyn(&[3, 2, 4]), |i| {
        (i[0] * 8 + i[1] * 4 + i[2]) as f32 * 0.1
    });
    let p32 = dir.path().join("a.npy");
    write_npy(&p32, &a).unwrap();
    assert_eq!(read_npy_f32(&p32).unwrap(), a);
    assert_eq!(read_npy_f64(&p32).unwrap(), a.mapv(f64::from));
    let b = ArrayD::from_shape_fn(IxDyn(&[5]), |i| 1.0 / (i[0] as f64 + 3.0));
    let p64 = dir.path().join("b.npy");
    write_npy(&p64, &b).unwrap();
    assert_eq!(read_npy_f64(&p64).unwrap(), b);
    assert_eq!(read_npy_f32(&p64).unwrap(), b.mapv(|x| x as f32));
    // Integer files are not floats: typed error naming the file and the dtype.
    let pi = dir.path().join("i.npy");
    write_npy(&pi, &ArrayD::<i64>::zeros(IxDyn(&[2]))).unwrap();
    assert_format_error(read_npy_f32(&pi), &pi, "int64");
}

#[test]
fn npz_round_trip_converts_dtypes() {
    let dir = tmp();
    let path = dir.path().join("model.npz");
    let shapedirs = ArrayD::from_shape_fn(IxDyn(&[4, 3, 2]), |i| {
        (i[0] + 10 * i[1] + 100 * i[2]) as f64 / 7.0
    });
    let faces = ArrayD::from_shape_fn(IxDyn(&[2, 3]), |i| (i[0] * 3 + i[1]) as u32);
    let kintree = ArrayD::from_shape_fn(IxDyn(&[2, 5]), |i| i[1] as i64 - i[0] as i64);
    let small = ArrayD::from_shape_fn(IxDyn(&[3]), |i| i[0] as f32 + 0.5);
    write_npz(
        &path,
        &[
            ("shapedirs", NpzValue::F64(shapedirs.clone())),
            ("f", NpzValue::U32(faces.clone())),
            ("kintree_table", NpzValue::I64(kintree.clone())),
            ("small", NpzValue::F32(small.clone())),
            ("i32", NpzValue::I32(ArrayD::from_elem(IxDyn(&[1]), -7))),
        ],
    )
    .unwrap();
    let mut npz = Npz::open(&path).unwrap();
    assert_eq!(
        npz.names(),
        &["shapedirs", "f", "kintree_table", "small", "i32"]
    );
    assert_eq!(npz.f64("shapedirs").unwrap(), shapedirs);
    assert_eq!(npz.f32("shapedirs").unwrap(), shapedirs.mapv(|x| x as f32));
    assert_eq!(npz.f64("small").unwrap(), small.mapv(f64::from));
    assert_eq!(npz.i64("f").unwrap(), faces.mapv(i64::from));
    assert_eq!(npz.i64("kintree_table").unwrap(), kintree);
    assert_eq!(npz.i64("i32").unwrap()[[0]], -7);
    // Typed errors name the file and the array.
    for (r, what) in [
        (npz.f64("f").map(|_| ()), "uint32"),
        (npz.i64("small").map(|_| ()), "float32"),
    ] {
        let msg = assert_format_error(r, &path, what);
        assert!(msg.contains("array `"), "{msg}");
    }
    let msg = assert_format_error(npz.f64("missing"), &path, "no such array");
    assert!(msg.contains("`missing`"), "{msg}");
}

#[test]
fn png_round_trip_8_and_16_bit_all_channel_counts() {
    let dir = tmp();
    for bit_depth in [8u8, 16] {
        for channels in 1..=4u8 {
            let (w, h) = (5u32, 3u32);
            let max = if bit_depth == 8 { 255u32 } else { 65535 };
            let data = (0..w * h * channels as u32)
                .map(|i| ((i * 7919 + 13) % (max + 1)) as u16)
                .collect();
            let img = Image::new(w, h, channels, bit_depth, data).unwrap();
            let path = dir.path().join(format!("i{bit_depth}_{channels}.png"));
            write_png(&path, &img).unwrap();
            let back = read_png(&path).unwrap();
            assert_eq!(back, img, "{bit_depth} bit, {channels} channels");
            let c = back.channel_f32(channels - 1).unwrap();
            assert_eq!(c.len(), (w * h) as usize);
            let last = img.data[(channels - 1) as usize] as f32 / max as f32;
            assert_eq!(c[0], last);
            assert_eq!(back.sample_f32(0, 0, channels - 1), Some(last));
            assert_eq!(back.sample_f32(w, 0, 0), None);
        }
    }
    assert!(Image::new(2, 2, 1, 8, vec![256; 4]).is_err());
    assert!(Image::new(2, 2, 5, 8, vec![0; 20]).is_err());
}

// ---------------------------------------------------------------------------------------
// FLAME reference data (skipped when ../shared is absent).

fn flame(test: &str) -> Option<PathBuf> {
    hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), test)
}

#[test]
fn flame_obj_has_face_corner_uvs() {
    let Some(dir) = flame("flame_obj_has_face_corner_uvs") else {
        return;
    };
    let m = read_obj(dir.join("flame_uv_mod.obj")).unwrap();
    assert_eq!((m.num_vertices(), m.num_faces()), (5023, 9976));
    let uvs = m.corner_uvs().expect("face-corner UVs");
    assert!(
        uvs.iter()
            .flatten()
            .all(|uv| (-1e-6..=1.0 + 1e-6).contains(&uv.x))
    );
    // Round trip through our writer keeps everything bit for bit.
    let t = tmp();
    let p = t.path().join("flame.obj");
    write_obj(&p, &m).unwrap();
    assert_eq!(read_obj(&p).unwrap(), m);
}

#[test]
fn flame_ply_loads_same_topology() {
    let Some(dir) = flame("flame_ply_loads_same_topology") else {
        return;
    };
    let ply = read_ply(dir.join("sample_flame.ply")).unwrap();
    assert_eq!((ply.num_vertices(), ply.num_faces()), (5023, 9976));
    let obj = read_obj(dir.join("flame_uv_mod.obj")).unwrap();
    assert_eq!(ply.faces(), obj.faces(), "same FLAME face list");
    // NPHM scale is 4x FLAME metres: the bounding boxes differ by about that factor.
    let (a, b) = (
        ply.bounding_box().unwrap().size(),
        obj.bounding_box().unwrap().size(),
    );
    let ratio = a.x / b.x;
    assert!((3.0..5.0).contains(&ratio), "scale ratio {ratio}");
}

#[test]
fn flame_triangle_uvs_npy() {
    let Some(dir) = flame("flame_triangle_uvs_npy") else {
        return;
    };
    let a = read_npy_f32(dir.join("flame_triangle_uvs.npy")).unwrap();
    assert_eq!(a.shape(), &[9976, 3, 2]);
    assert!(a.iter().all(|&x| (0.0..=1.0).contains(&x)));
    let b = read_npy_f64(dir.join("flame_triangle_uvs.npy")).unwrap();
    assert_eq!(b.mapv(|x| x as f32), a);
}

#[test]
fn flame_masks_are_1024_square() {
    let Some(dir) = flame("flame_masks_are_1024_square") else {
        return;
    };
    for name in [
        "flame_uv_mask_stage1_allowed_no_face.png",
        "flame_uv_mask_stage2_allowed_no_face.png",
    ] {
        let img = read_png(dir.join(name)).unwrap();
        assert_eq!((img.width, img.height), (1024, 1024), "{name}");
        let c = img.channel_f32(0).unwrap();
        // A mask: both allowed (white) and forbidden (black) texels occur.
        assert!(
            c.iter().any(|&x| x > 0.5) && c.iter().any(|&x| x < 0.5),
            "{name}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Bad files: each error class gives the right kind of error, naming the file.

/// Assert `r` is an error of a file-naming kind whose message names `path` and contains
/// `needle`; returns the message.
#[track_caller]
fn assert_format_error<T: std::fmt::Debug>(
    r: hc_geom::Result<T>,
    path: &Path,
    needle: &str,
) -> String {
    let e = r.expect_err("expected an error");
    let msg = e.to_string();
    assert!(
        matches!(
            e,
            GeomError::Format { .. } | GeomError::InvalidMeshFile { .. } | GeomError::Io { .. }
        ),
        "wrong kind: {e:?}"
    );
    assert!(
        msg.contains(&path.display().to_string()),
        "message does not name the file: {msg}"
    );
    assert!(msg.contains(needle), "message lacks `{needle}`: {msg}");
    msg
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn missing_files_are_io_errors() {
    let dir = tmp();
    let p = dir.path().join("nope");
    for (r, ext) in [
        (read_obj(p.with_extension("obj")).map(|_| ()), "obj"),
        (read_ply(p.with_extension("ply")).map(|_| ()), "ply"),
        (read_npy_f32(p.with_extension("npy")).map(|_| ()), "npy"),
        (Npz::open(p.with_extension("npz")).map(|_| ()), "npz"),
        (read_png(p.with_extension("png")).map(|_| ()), "png"),
    ] {
        let e = r.unwrap_err();
        assert!(matches!(e, GeomError::Io { .. }), "{ext}: {e:?}");
        assert!(
            e.to_string()
                .contains(&p.with_extension(ext).display().to_string())
        );
    }
}

#[test]
fn bad_obj_files() {
    let d = tmp();
    let d = d.path();
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    let cases: &[(&str, String, &str)] = &[
        (
            "quad.obj",
            format!("{tri}v 1 1 0\nf 1 2 3\nf 1 2 4 3\n"),
            "face 1 has 4 vertices",
        ),
        (
            "partial_uv.obj",
            format!("{tri}vt 0 0\nf 1/1 2/1 3/1\nf 3 2 1\n"),
            "partial UVs",
        ),
        (
            "mixed_uv.obj",
            format!("{tri}vt 0 0\nf 1/1 2 3/1\n"),
            "some corners",
        ),
        (
            "range.obj",
            format!("{tri}f 1 2 7\n"),
            "references vertex 6",
        ),
        ("zero.obj", format!("{tri}f 0 1 2\n"), "index 0"),
        (
            "negative.obj",
            format!("{tri}f -1 -2 -9\n"),
            "relative v index -9",
        ),
        (
            "vt_range.obj",
            format!("{tri}vt 0 0\nf 1/1 2/1 3/5\n"),
            "vt 5",
        ),
        (
            "nan.obj",
            "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_string(),
            "non-finite",
        ),
        (
            "inf.obj",
            format!("{tri}v inf 0 0\nf 1 2 3\n"),
            "non-finite",
        ),
        ("garbage.obj", "v 0 zero 0\n".to_string(), "not a number"),
        ("short.obj", "v 0 0\n".to_string(), "expected 3 numbers"),
        ("empty.obj", String::new(), "no vertices"),
        ("nofaces.obj", tri.to_string(), "no faces"),
        ("repeat.obj", format!("{tri}f 1 1 2\n"), "repeats a vertex"),
    ];
    for (name, text, needle) in cases {
        let p = write(d, name, text);
        assert_format_error(read_obj(&p), &p, needle);
    }
    // Truncated mid-number still reads as a (different) valid file or a typed error.
    let p = write(d, "cut.obj", format!("{tri}f 1 2"));
    assert_format_error(read_obj(&p), &p, "face 0 has 2 vertices");
}

fn ply_text(
    vertex_type: &str,
    n_vertices: usize,
    body: &str,
    face_prop: &str,
    n_faces: usize,
) -> String {
    format!(
        "ply\nformat ascii 1.0\nelement vertex {n_vertices}\nproperty {vertex_type} x\n\
         property {vertex_type} y\nproperty {vertex_type} z\nelement face {n_faces}\n\
         {face_prop}\nend_header\n{body}"
    )
}

#[test]
fn bad_ply_files() {
    let d = tmp();
    let d = d.path();
    let verts = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n";
    let idx = "property list uchar int vertex_indices";
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "quad.ply",
            ply_text("float", 4, &format!("{verts}4 0 1 3 2\n"), idx, 1),
            "face 0 has 4 vertices",
        ),
        (
            "negative.ply",
            ply_text("float", 4, &format!("{verts}3 0 -1 2\n"), idx, 1),
            "negative vertex index -1",
        ),
        (
            "range.ply",
            ply_text("float", 4, &format!("{verts}3 0 1 9\n"), idx, 1),
            "references vertex 9",
        ),
        (
            "count.ply",
            ply_text("float", 5, &format!("{verts}3 0 1 2\n"), idx, 1),
            "end of file while reading element 'face'",
        ),
        (
            "truncated.ply",
            ply_text("float", 4, "0 0 0\n1 0", idx, 1),
            "bad or truncated PLY data",
        ),
        (
            "noindices.ply",
            ply_text(
                "float",
                4,
                &format!("{verts}3 0 1 2\n"),
                "property list uchar int corners",
                1,
            ),
            "no `vertex_indices`",
        ),
        (
            "floatidx.ply",
            ply_text(
                "float",
                4,
                &format!("{verts}3 0 1 2\n"),
                "property list uchar float vertex_indices",
                1,
            ),
            "not a list of integers",
        ),
        (
            "texcoord.ply",
            ply_text(
                "float",
                4,
                &format!("{verts}3 0 1 2 4 0 0 1 1\n"),
                &format!("{idx}\nproperty list uchar float texcoord"),
                1,
            ),
            "expected 6",
        ),
        (
            "nofaces.ply",
            ply_text("float", 4, verts, idx, 0),
            "no faces",
        ),
        (
            "novertices.ply",
            ply_text("float", 0, "", idx, 0),
            "no vertices",
        ),
        (
            "badtype.ply",
            ply_text("quux", 4, verts, idx, 0),
            "bad PLY header",
        ),
        ("notply.ply", "solid cube\n".to_string(), "bad PLY header"),
        (
            "noprops.ply",
            "ply\nformat ascii 1.0\nelement vertex 99999999\nend_header\n".to_string(),
            "no properties",
        ),
    ];
    for (name, text, needle) in &cases {
        let p = write(d, name, text);
        assert_format_error(read_ply(&p), &p, needle);
    }
    // A count no file of this size can hold is refused before parsing.
    let big = ply_text("float", 1_000_000_000, "", idx, 0).replace("ascii", "binary_little_endian");
    let p = write(d, "claims.ply", big);
    assert_format_error(read_ply(&p), &p, "claims 1000000000 items");
    // NaN coordinates (binary: the ascii grammar has no `nan`).
    let mut bytes = ply_text("float", 3, "", idx, 1)
        .replace("ascii", "binary_little_endian")
        .into_bytes();
    for x in [f32::NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        bytes.extend(x.to_le_bytes());
    }
    bytes.push(3);
    for i in [0i32, 1, 2] {
        bytes.extend(i.to_le_bytes());
    }
    let p = write(d, "nan.ply", &bytes);
    assert_format_error(read_ply(&p), &p, "non-finite");
    assert_format_error(read_point_cloud(&p), &p, "non-finite");
    // Binary files cut short are typed errors in both byte orders.
    for enc in [
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        let p = d.join(format!("bin_{enc:?}.ply"));
        write_ply(&p, &square(true), enc).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 5]).unwrap();
        assert_format_error(read_ply(&p), &p, "truncated");
    }
}

fn npy_bytes(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((dict.len() as u16).to_le_bytes());
    out.extend(dict.as_bytes());
    out.extend(data);
    out
}

#[test]
fn bad_npy_files() {
    let d = tmp();
    let d = d.path();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("ok.npy", npy_bytes("<f4", "(2,)", &[0; 8]), ""),
        (
            "truncated.npy",
            npy_bytes("<f4", "(3,)", &[0; 8]),
            "truncated",
        ),
        (
            "extra.npy",
            npy_bytes("<f4", "(1,)", &[0; 8]),
            "trailing bytes",
        ),
        (
            "huge.npy",
            npy_bytes("<f8", "(1000000000000,)", &[0; 8]),
            "truncated",
        ),
        (
            "overflow.npy",
            npy_bytes("<f8", "(4294967296, 4294967296, 4294967296)", &[]),
            "overflows",
        ),
        (
            "dtype.npy",
            npy_bytes("<c8", "(1,)", &[0; 8]),
            "unsupported dtype",
        ),
        (
            "half.npy",
            npy_bytes("<f2", "(1,)", &[0; 2]),
            "unsupported dtype",
        ),
        (
            "nested.npy",
            npy_bytes("<f4", "((((((((((((1,),),),),),),),),),),)", &[]),
            "nested",
        ),
        ("magic.npy", b"PK\x03\x04 not numpy".to_vec(), "magic"),
        (
            "header.npy",
            b"\x93NUMPY\x01\x00\xff\x00{'descr'".to_vec(),
            "truncated .npy header",
        ),
        (
            "badheader.npy",
            npy_bytes("<f4", "'two'", &[]),
            "bad .npy header",
        ),
    ];
    for (name, bytes, needle) in &cases {
        let p = write(d, name, bytes);
        if needle.is_empty() {
            assert_eq!(read_npy_f32(&p).unwrap().shape(), &[2]);
        } else {
            assert_format_error(read_npy_f32(&p), &p, needle);
        }
    }
}

#[test]
fn bad_npz_and_png_files() {
    let d = tmp();
    let d = d.path();
    let p = write(d, "notzip.npz", b"hello");
    assert_format_error(Npz::open(&p), &p, "not a valid .npz");
    // A valid archive whose entry is a truncated array.
    let good = d.join("good.npz");
    write_npz(&good, &[("a", NpzValue::F32(ArrayD::zeros(IxDyn(&[4]))))]).unwrap();
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    z.start_file("a.npy", zip::write::SimpleFileOptions::default())
        .unwrap();
    std::io::Write::write_all(&mut z, &npy_bytes("<f4", "(4,)", &[0; 12])).unwrap();
    let p = write(d, "cut.npz", z.finish().unwrap().into_inner());
    let msg = assert_format_error(Npz::open(&p).unwrap().f32("a"), &p, "truncated");
    assert!(msg.contains("array `a`"), "{msg}");

    let p = write(d, "notpng.png", b"\x89PNG\r\n\x1a\nnope");
    assert_format_error(read_png(&p), &p, "cannot decode PNG");
    // A PNG header claiming 100000x100000 pixels is refused before decoding.
    let img = Image::new(1, 1, 1, 8, vec![7]).unwrap();
    let small = d.join("small.png");
    write_png(&small, &img).unwrap();
    let mut bytes = std::fs::read(&small).unwrap();
    bytes[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    bytes[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let crc = crc32(&bytes[12..29]);
    bytes[29..33].copy_from_slice(&crc.to_be_bytes());
    let p = write(d, "bomb.png", bytes);
    assert_format_error(read_png(&p), &p, "limit");
}

/// CRC-32 (ISO-HDLC) as PNG chunks use, to forge a consistent header.
fn crc32(data: &[u8]) -> u32 {
    let mut c = u32::MAX;
    for &b in data {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}
