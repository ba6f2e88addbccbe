//! Depth frames: a sphere cast through a pinhole camera, written as a 16-bit PNG and read
//! back, back-projects onto the sphere within the quantisation; normals face the camera and
//! follow the surface; bad camera files and frames are refused naming the file.

use glam::Vec3;
use hc_geom::depth::{
    DepthCamera, DepthFrame, PoseFile, back_project, cast_depth, read_camera, read_depth_frame,
    read_depth_points, write_camera, write_depth_png,
};
use hc_geom::mesh::primitives::icosphere;

fn camera(depth_scale: f64) -> DepthCamera {
    DepthCamera::looking_at(
        Vec3::new(0.3, 0.2, 3.0),
        Vec3::ZERO,
        Vec3::Y,
        64,
        48,
        40.0,
        depth_scale,
    )
    .unwrap()
}

#[test]
fn a_cast_sphere_back_projects_onto_itself_within_the_quantisation() {
    let sphere = icosphere(4);
    let cam = camera(1e-4);
    let frame = cast_depth(&sphere, &cam, 10.0).unwrap();
    assert!(
        frame.measured() > 300,
        "{} pixels see the sphere",
        frame.measured()
    );
    let dir = tempfile::tempdir().unwrap();
    let (png, json) = (dir.path().join("d.png"), dir.path().join("c.json"));
    write_depth_png(&png, &frame, &cam).unwrap();
    write_camera(&json, &cam).unwrap();
    // (serde_json's float parsing may differ from the written value in the last ulp.)
    let back = read_camera(&json).unwrap();
    assert_eq!((back.width, back.height), (cam.width, cam.height));
    let ((r0, t0), (r1, t1)) = (
        cam.rotation_translation().unwrap(),
        back.rotation_translation().unwrap(),
    );
    assert!(r0.abs_diff_eq(r1, 1e-12) && t0.abs_diff_eq(t1, 1e-12));
    assert!((back.fx - cam.fx).abs() < 1e-12 && (back.cy - cam.cy).abs() < 1e-12);
    let read = read_depth_frame(&png, &cam).unwrap();
    for (a, b) in frame.depth.iter().zip(&read.depth) {
        assert!((a - b).abs() <= 0.5e-4 + 1e-9, "{a} vs {b}");
    }
    let cloud = read_depth_points(&png, &json).unwrap();
    assert_eq!(cloud.points.len(), frame.measured());
    let centre = Vec3::new(0.3, 0.2, 3.0);
    let normals = cloud.normals.as_ref().unwrap();
    // The icosphere's facets lie within 1 − cos(π/(5·16)) ≈ 8e-4 of the unit sphere.
    let mut bent = 0;
    for (p, n) in cloud.points.iter().zip(normals) {
        let r = p.length();
        assert!((r - 1.0).abs() < 2e-3, "point {p} at radius {r}");
        assert!(n.dot(centre - *p) > 0.0, "normal {n} at {p} faces away");
        if n.dot(p.normalize()) < 0.95 {
            bent += 1;
        }
    }
    // Only silhouette pixels (one-sided differences across a grazing surface) may bend.
    assert!(
        bent * 10 < cloud.points.len(),
        "{bent} normals off the surface's"
    );
}

#[test]
fn back_projection_inverts_the_cast_exactly_without_quantisation() {
    let sphere = icosphere(3);
    let cam = camera(1e-4);
    let frame = cast_depth(&sphere, &cam, 10.0).unwrap();
    let cloud = back_project(&frame, &cam).unwrap();
    let index = hc_geom::spatial::MeshIndex::build(&sphere).unwrap();
    for p in &cloud.points {
        let d = index.closest_point(*p).dist2.sqrt();
        assert!(d < 1e-5, "{p} lies {d} off the surface");
    }
}

#[test]
fn the_pose_convention_is_camera_to_world() {
    // A camera at (0, 0, 2) looking down −z (R = diag(1, −1, −1)): the principal point at
    // depth 2 is the world origin; a pixel to the right lands at +x, one below at −y.
    let cam = DepthCamera {
        width: 3,
        height: 3,
        fx: 10.0,
        fy: 10.0,
        cx: 1.0,
        cy: 1.0,
        depth_scale: 1.0,
        pose: PoseFile::Matrix([
            [1.0, 0.0, 0.0, 0.0],
            [0.0, -1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0, 2.0],
            [0.0, 0.0, 0.0, 1.0],
        ]),
    };
    let mut depth = vec![0.0; 9];
    depth[4] = 2.0;
    depth[5] = 2.0;
    depth[7] = 2.0;
    let cloud = back_project(
        &DepthFrame {
            width: 3,
            height: 3,
            depth,
        },
        &cam,
    )
    .unwrap();
    let near = |a: Vec3, b: Vec3| (a - b).length() < 1e-6;
    assert!(near(cloud.points[0], Vec3::ZERO), "{:?}", cloud.points);
    assert!(near(cloud.points[1], Vec3::new(0.2, 0.0, 0.0)));
    assert!(near(cloud.points[2], Vec3::new(0.0, -0.2, 0.0)));
    // A plane facing the camera at +z: exact where both axes have a neighbour, the
    // direction back to the camera where one has none.
    let normals = cloud.normals.unwrap();
    assert!(near(normals[0], Vec3::Z), "{}", normals[0]);
    for n in &normals[1..] {
        assert!(n.dot(Vec3::Z) > 0.99, "{n}");
    }
}

fn error_of(r: hc_geom::Result<impl std::fmt::Debug>) -> String {
    let e = r.expect_err("should be refused").to_string();
    assert!(!e.contains('\n'), "one line: {e}");
    e
}

#[test]
fn bad_cameras_and_frames_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cam = camera(1e-3);
    let good = serde_json::to_value(&cam).unwrap();
    let write = |name: &str, v: &serde_json::Value| {
        let p = d.join(name);
        std::fs::write(&p, v.to_string()).unwrap();
        p
    };
    for (field, value, says) in [
        ("fx", serde_json::json!(0.0), "fx"),
        ("fy", serde_json::json!(-3.0), "fy"),
        ("depth_scale", serde_json::json!(0.0), "depth_scale"),
        ("width", serde_json::json!(0), "width"),
        ("height", serde_json::json!(100_000), "height"),
        ("cx", serde_json::json!("x"), "not a depth camera"),
        (
            "pose",
            serde_json::json!([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]),
            "rotation",
        ),
        (
            "pose",
            serde_json::json!([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [1, 0, 0, 1]]),
            "last row",
        ),
    ] {
        let mut v = good.clone();
        v[field] = value;
        let p = write("bad.json", &v);
        let e = error_of(read_camera(&p));
        assert!(e.contains("bad.json") && e.contains(says), "{field}: {e}");
    }
    let e = error_of(read_camera(write(
        "nan.json",
        &serde_json::json!({"fx": 1}),
    )));
    assert!(e.contains("nan.json"), "{e}");
    let e = error_of(read_camera(d.join("missing.json")));
    assert!(e.contains("missing.json"), "{e}");

    // Frames: another size, all zeros, an 8-bit PNG, negative or infinite samples.
    let png = d.join("zero.png");
    hc_geom::io::write_png(
        &png,
        &hc_geom::io::Image::new(64, 48, 1, 16, vec![0; 64 * 48]).unwrap(),
    )
    .unwrap();
    let e = error_of(read_depth_frame(&png, &cam));
    assert!(
        e.contains("zero.png") && e.contains("no measurement"),
        "{e}"
    );
    let small = d.join("small.png");
    hc_geom::io::write_png(
        &small,
        &hc_geom::io::Image::new(32, 48, 1, 16, vec![7; 32 * 48]).unwrap(),
    )
    .unwrap();
    let e = error_of(read_depth_frame(&small, &cam));
    assert!(e.contains("small.png") && e.contains("32×48"), "{e}");
    let eight = d.join("eight.png");
    hc_geom::io::write_png(
        &eight,
        &hc_geom::io::Image::new(64, 48, 1, 8, vec![7; 64 * 48]).unwrap(),
    )
    .unwrap();
    let e = error_of(read_depth_frame(&eight, &cam));
    assert!(e.contains("eight.png") && e.contains("16-bit"), "{e}");
    for (name, bad) in [("neg.npy", -1.0f32), ("inf.npy", f32::INFINITY)] {
        let mut a = ndarray::ArrayD::<f32>::from_elem(vec![48, 64], 1.0);
        a[[3, 5]] = bad;
        let p = d.join(name);
        hc_geom::io::write_npy(&p, &a).unwrap();
        let e = error_of(read_depth_frame(&p, &cam));
        assert!(e.contains(name) && e.contains("row 3, column 5"), "{e}");
    }
    // NaN in an `.npy` is no measurement, like 0.
    let mut a = ndarray::ArrayD::<f32>::from_elem(vec![48, 64], 2000.0);
    a[[0, 0]] = f32::NAN;
    let p = d.join("nan.npy");
    hc_geom::io::write_npy(&p, &a).unwrap();
    let f = read_depth_frame(&p, &cam).unwrap();
    assert_eq!(f.measured(), 64 * 48 - 1);
    assert!((f.depth[1] - 2.0).abs() < 1e-12);
    let e = error_of(read_depth_frame(d.join("d.exr"), &cam));
    assert!(e.contains("d.exr") && e.contains(".png or .npy"), "{e}");
    // Depths that do not fit 16 bits at the camera's scale are refused when writing.
    let far = DepthFrame {
        width: 64,
        height: 48,
        depth: vec![100.0; 64 * 48],
    };
    let e = error_of(write_depth_png(d.join("far.png"), &far, &cam));
    assert!(e.contains("16 bits"), "{e}");
}
