//! FLAME `.npz` loading: a synthetic export (float32 template, uint32 kintree with the
//! pickle's 4294967295 root, pre-flattened posedirs) loads to the same model as the arrays.

mod common;

use burn::tensor::{Device, Tensor};
use hc_geom::tensor::tensor_to_f64;
use hc_optim::OptimError;
use hc_optim::head::{FlameConfig, FlameModel, HeadModel, HeadParams};
use ndarray::{ArrayD, IxDyn};
use ndarray_npy::NpzWriter;

fn write(path: &std::path::Path, s: &common::Synthetic, skip: Option<&str>) {
    let a = &s.arrays;
    let nv = s.positions.len();
    let mut w = NpzWriter::new(std::fs::File::create(path).unwrap());
    let add_f64 = |w: &mut NpzWriter<std::fs::File>, k: &str, x: &ArrayD<f64>| {
        if skip != Some(k) {
            w.add_array(k, x).unwrap();
        }
    };
    add_f64(&mut w, "shapedirs", &a.shapedirs);
    // smplx-style [36, 3V] posedirs.
    let flat = a
        .posedirs
        .clone()
        .into_shape_with_order(IxDyn(&[3 * nv, 36]))
        .unwrap();
    add_f64(&mut w, "posedirs", &flat.t().to_owned());
    add_f64(&mut w, "J_regressor", &a.j_regressor);
    add_f64(&mut w, "weights", &a.weights);
    add_f64(
        &mut w,
        "lmk_bary_coords",
        a.lmk_bary_coords.as_ref().unwrap(),
    );
    w.add_array("v_template", &a.v_template.mapv(|x| x as f32))
        .unwrap();
    let kt: ArrayD<u32> = a.kintree_table.mapv(|x| x as u32); // -1 → 4294967295
    w.add_array("kintree_table", &kt).unwrap();
    w.add_array("f", &a.f.mapv(|x| x as i32)).unwrap();
    w.add_array("lmk_faces_idx", a.lmk_faces_idx.as_ref().unwrap())
        .unwrap();
    w.finish().unwrap();
}

#[test]
fn npz_round_trip_gives_the_same_model() {
    let (p, f) = common::small_template(6, 10);
    let s = common::synthetic(&p, &f, 5, 3, 6, 4);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flame.npz");
    write(&path, &s, None);
    let dev = Device::flex();
    let cfg = FlameConfig {
        first_expression: 5,
        ..Default::default()
    };
    let loaded = FlameModel::load_npz(&path, cfg, &dev).unwrap();
    let direct = FlameModel::from_arrays(s.arrays.clone(), cfg, &dev).unwrap();
    assert_eq!(loaded.dims(), direct.dims());
    assert_eq!(
        loaded.template().mesh.faces(),
        direct.template().mesh.faces()
    );
    assert_eq!(loaded.landmark_embedding(), direct.landmark_embedding());
    let mut params = HeadParams::zeros(2, loaded.dims(), &dev);
    params.pose = Tensor::<1>::from_floats(vec![0.1f32; 30].as_slice(), &dev).reshape([2, 15]);
    params.shape = Tensor::ones([2, 5], &dev);
    params.expression = Tensor::ones([2, 3], &dev).mul_scalar(-0.5);
    let a = tensor_to_f64(loaded.vertices(&params).unwrap()).unwrap();
    let b = tensor_to_f64(direct.vertices(&params).unwrap()).unwrap();
    assert_eq!(a, b);
    let la = tensor_to_f64(loaded.landmarks(&params).unwrap()).unwrap();
    let lb = tensor_to_f64(direct.landmarks(&params).unwrap()).unwrap();
    assert_eq!(la, lb);
}

#[test]
fn npz_missing_key_names_file_and_key() {
    let (p, f) = common::small_template(4, 6);
    let s = common::synthetic(&p, &f, 2, 2, 3, 4);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.npz");
    write(&path, &s, Some("weights"));
    let err = FlameModel::load_npz(&path, FlameConfig::default(), &Device::flex()).unwrap_err();
    assert!(
        matches!(err, OptimError::MissingKey { ref key, .. } if key == "weights"),
        "{err}"
    );
    assert!(err.to_string().contains("broken.npz"), "{err}");
    let err = FlameModel::load_npz(
        dir.path().join("absent.npz"),
        FlameConfig::default(),
        &Device::flex(),
    )
    .unwrap_err();
    assert!(matches!(err, OptimError::Geom(_)), "{err}");
}
