//! The UV pipeline on built-in data (an icosphere with a two-island seam layout) and, when
//! `../shared/data/flame` is present, on the FLAME layouts.

use glam::{Vec2, Vec3};
use hc_geom::TriMesh;
use hc_geom::io::{Image, write_png};
use hc_geom::mesh::primitives::{hemisphere_uvs, icosphere};
use hc_geom::subdiv::SubdivisionParams;
use hc_geom::uv::*;

fn seam_sphere(levels: u32) -> (TriMesh, UvLayout) {
    let m = icosphere(levels);
    let layout = UvLayout::new(hemisphere_uvs(&m)).unwrap();
    (m, layout)
}

fn median(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

/// Figures of the linear-field check: bake `(s − 1)·p` (the mesh scaled by `s` minus
/// itself), sample it back at every vertex's own UVs, split by seam / not seam.
#[derive(Debug)]
struct LinearFieldReport {
    median_rel_away: f32,
    max_rel_away: f32,
    max_rel_seam: f32,
    seam_max_difference: f32,
    covered: usize,
    outside: usize,
    overlapped: usize,
}

fn linear_field(mesh: &TriMesh, layout: &UvLayout, res: usize, padding: u32) -> LinearFieldReport {
    let scaled = mesh.map_positions(|p| p * 1.1).unwrap();
    let baked = bake_offset_map(mesh, &scaled, layout, &BakeOptions::square(res, padding)).unwrap();
    let nv = mesh.num_vertices();
    let got = sample_vertex_values(&baked.map, nv, mesh.faces(), layout).unwrap();
    let seams = seam_vertices(nv, mesh.faces(), layout, SEAM_TOLERANCE).unwrap();
    // Vertices with a face excluded from rasterisation have no valid value near them.
    let mut touches_excluded = vec![false; nv];
    for (f, r) in mesh.faces().iter().zip(layout.rasterised()) {
        if !r {
            f.iter().for_each(|&v| touches_excluded[v as usize] = true);
        }
    }
    // Vertices with a UV outside the map (FLAME's custom layout puts 186 neck triangles
    // above v = 1) read the clamped border: left out of the figures, counted.
    let copies = vertex_corner_uvs(nv, mesh.faces(), layout, SEAM_TOLERANCE).unwrap();
    // Vertices of faces that overlap another face in UV space (FLAME's eyeballs share one
    // island) read the other face's values: left out, counted.
    let mut overlapped = 0;
    for (v, foreign) in baked
        .vertices_reading_foreign_texels(nv)
        .into_iter()
        .enumerate()
    {
        if foreign && !touches_excluded[v] {
            touches_excluded[v] = true;
            overlapped += 1;
        }
    }
    let mut outside = 0;
    for (v, list) in copies.iter().enumerate() {
        if list
            .iter()
            .any(|uv| uv.x < 0.0 || uv.x > 1.0 || uv.y < 0.0 || uv.y > 1.0)
        {
            touches_excluded[v] = true;
            outside += 1;
        }
    }
    let (mut away, mut seam) = (Vec::new(), Vec::new());
    for v in 0..nv {
        let want = mesh.positions()[v] * 0.1;
        let g = Vec3::new(got[3 * v], got[3 * v + 1], got[3 * v + 2]);
        let rel = (g - want).length() / want.length().max(1e-12);
        if touches_excluded[v] {
            continue;
        }
        if seams[v] {
            seam.push(rel)
        } else {
            away.push(rel)
        }
    }
    let foreign = baked.vertices_reading_foreign_texels(nv);
    let report = seam_report(&baked.map, nv, mesh.faces(), layout, Some(&foreign)).unwrap();
    LinearFieldReport {
        median_rel_away: median(away.clone()),
        max_rel_away: away.iter().copied().fold(0.0, f32::max),
        max_rel_seam: seam.iter().copied().fold(0.0, f32::max),
        seam_max_difference: report.max_difference,
        covered: baked.covered.iter().filter(|c| **c).count(),
        outside,
        overlapped,
    }
}

#[test]
fn sphere_layout_has_a_seam_and_unambiguous_vertex_uvs_elsewhere() {
    let (m, layout) = seam_sphere(3);
    let nv = m.num_vertices();
    let seams = seam_vertices(nv, m.faces(), &layout, SEAM_TOLERANCE).unwrap();
    let n_seam = seams.iter().filter(|s| **s).count();
    assert!(n_seam > 10 && n_seam < nv / 4, "{n_seam} seam vertices");
    let vuv = vertex_uvs(nv, m.faces(), &layout, SEAM_TOLERANCE).unwrap();
    for v in 0..nv {
        assert_eq!(vuv[v].is_none(), seams[v]);
    }
    let split = split_seams(nv, m.faces(), &layout, SEAM_TOLERANCE).unwrap();
    assert_eq!(
        split.uvs.len(),
        nv + n_seam,
        "each seam vertex gets one extra copy"
    );
    assert_eq!(split.faces.len(), m.num_faces());
}

#[test]
fn linear_field_round_trips_within_the_bilinear_bound_on_the_sphere() {
    let (m, layout) = seam_sphere(4);
    let r = linear_field(&m, &layout, 256, 4);
    eprintln!("sphere L4, 256², padding 4: {r:?}");
    assert!(r.covered > 0);
    assert_eq!(r.outside, 0, "the sphere layout stays inside the map");
    assert_eq!(r.overlapped, 0, "nor does it overlap itself");
    // A texel is 1/256; the field's UV gradient jumps between faces by O(|∇|) ≈ 0.1/0.22,
    // so the bilinear error is of order 1e-3 relative.
    assert!(r.median_rel_away < 1e-2, "{r:?}");
    assert!(r.max_rel_away < 5e-2, "{r:?}");
    assert!(r.max_rel_seam < 0.1, "{r:?}");
    assert!(r.seam_max_difference < 0.1 * 0.1, "{r:?}");
    // Without padding the seam copies read half-empty texels: much worse.
    let bare = linear_field(&m, &layout, 256, 0);
    assert!(
        bare.max_rel_seam > 2.0 * r.max_rel_seam,
        "{bare:?} vs {r:?}"
    );
}

#[test]
fn constant_field_bakes_and_samples_to_the_constant_everywhere_it_is_padded() {
    let (m, layout) = seam_sphere(2);
    let nv = m.num_vertices();
    let values = vec![0.5f32, -2.0].repeat(nv);
    let baked = bake_vertex_values(
        nv,
        m.faces(),
        &layout,
        &values,
        2,
        &BakeOptions::square(64, 3),
    )
    .unwrap();
    for (i, f) in baked.filled.iter().enumerate() {
        if *f {
            assert!((baked.map.data()[i] - 0.5).abs() < 1e-5);
            assert!((baked.map.data()[64 * 64 + i] + 2.0).abs() < 1e-5);
        }
    }
    let back = sample_vertex_values(&baked.map, nv, m.faces(), &layout).unwrap();
    assert!(
        back.chunks(2)
            .all(|c| (c[0] - 0.5).abs() < 1e-5 && (c[1] + 2.0).abs() < 1e-5)
    );
    assert!(
        bake_vertex_values(
            nv,
            m.faces(),
            &layout,
            &values[1..],
            2,
            &BakeOptions::square(8, 0)
        )
        .is_err()
    );
}

#[test]
fn bake_rejects_mismatched_topology() {
    let (m, layout) = seam_sphere(1);
    let other = icosphere(2);
    assert!(bake_offset_map(&m, &other, &layout, &BakeOptions::square(16, 0)).is_err());
    // A layout of another topology (20 faces for an 80-face mesh).
    let (_, layout0) = seam_sphere(0);
    assert!(bake_offset_map(&m, &m, &layout0, &BakeOptions::square(16, 0)).is_err());
    // Non-finite values are refused.
    let mut bad = vec![0.0f32; m.num_vertices()];
    bad[3] = f32::NAN;
    let opts = BakeOptions::square(16, 0);
    assert!(bake_vertex_values(m.num_vertices(), m.faces(), &layout, &bad, 1, &opts).is_err());
}

/// Subdivide the seam sphere; its dense layout from the exact corner parents never
/// straddles; the per-vertex route (closest points) detects straddling faces, and both
/// agree wherever the per-vertex route rasterises.
#[test]
fn layout_transfer_to_a_dense_mesh_excludes_seam_straddling_faces() {
    let (coarse, layout) = seam_sphere(1);
    let coarse = coarse
        .with_corner_uvs(Some(layout.corner_uvs().to_vec()))
        .unwrap();
    let (sub, parents) =
        subdivide_with_parents(&coarse, &SubdivisionParams::Uniform { levels: 2 }).unwrap();
    let dense = &sub.mesh;
    let exact = transfer_layout(&parents, coarse.faces(), &layout).unwrap();
    assert_eq!(exact.num_excluded(), 0);
    assert_eq!(
        exact.corner_uvs(),
        dense.corner_uvs().unwrap(),
        "the subdivision's own UVs"
    );
    // The adaptive (MeshLab-style) mode the HeadCraft pipeline uses carries parents too.
    let adaptive = SubdivisionParams::Adaptive {
        max_edge: 0.3,
        iterations: 2,
    };
    let (asub, aparents) = subdivide_with_parents(&coarse, &adaptive).unwrap();
    let plain = hc_geom::subdiv::subdivide(&coarse, &adaptive).unwrap();
    assert_eq!(
        asub.mesh.faces(),
        plain.mesh.faces(),
        "same topology as a plain run"
    );
    assert!(plain.mesh.num_faces() > coarse.num_faces());
    let alayout = transfer_layout(&aparents, coarse.faces(), &layout).unwrap();
    assert_eq!(alayout.num_excluded(), 0);
    for (a, b) in alayout
        .corner_uvs()
        .iter()
        .zip(plain.mesh.corner_uvs().unwrap())
    {
        for k in 0..3 {
            assert!((a[k] - b[k]).length() < 1e-6, "{a:?} vs {b:?}");
        }
    }
    // A second layout of the coarse mesh (mirror the islands) transfers the same way.
    let mirrored: Vec<[Vec2; 3]> = layout
        .corner_uvs()
        .iter()
        .map(|c| c.map(|uv| Vec2::new(1.0 - uv.x, uv.y)))
        .collect();
    let mirrored = UvLayout::new(mirrored).unwrap();
    let t = transfer_layout(&parents, coarse.faces(), &mirrored).unwrap();
    for (a, b) in t.corner_uvs().iter().zip(exact.corner_uvs()) {
        for k in 0..3 {
            assert!((a[k].x - (1.0 - b[k].x)).abs() < 1e-6 && (a[k].y - b[k].y).abs() < 1e-6);
        }
    }
    // Per-vertex route: project the dense vertices onto the coarse mesh. Seam vertices of
    // the dense mesh lie on coarse seam edges; the faces next to them are re-expressed in
    // their own coarse face, so only genuinely ambiguous ones are excluded.
    let located = locate_vertices(&coarse, dense.positions()).unwrap();
    let per_vertex = corner_parents_from_locations(dense.faces(), &located).unwrap();
    let t = transfer_layout(&per_vertex, coarse.faces(), &layout).unwrap();
    let nf = dense.num_faces();
    assert!(
        t.num_excluded() < nf / 10,
        "{} of {nf} excluded",
        t.num_excluded()
    );
    // Every kept face's UV triangle is small (no smear across the map).
    for (c, r) in t.corner_uvs().iter().zip(t.rasterised()) {
        if *r {
            let perim = (c[0] - c[1]).length() + (c[1] - c[2]).length() + (c[2] - c[0]).length();
            assert!(perim < 0.3, "kept face with UV perimeter {perim}");
        }
    }
    // Constructed straddle: a dense face whose corners sit in coarse faces on both sides.
    let seams = seam_vertices(
        coarse.num_vertices(),
        coarse.faces(),
        &layout,
        SEAM_TOLERANCE,
    )
    .unwrap();
    let front = (0..coarse.num_faces())
        .find(|&f| {
            let uv = layout.corner_uvs()[f];
            uv[0].x < 0.5 && coarse.faces()[f].iter().any(|&v| seams[v as usize])
        })
        .unwrap();
    let v = *coarse.faces()[front]
        .iter()
        .find(|&&v| seams[v as usize])
        .unwrap();
    let back = (0..coarse.num_faces())
        .find(|&f| layout.corner_uvs()[f][0].x > 0.5 && coarse.faces()[f].contains(&v))
        .unwrap();
    let inner = Vec3::splat(1.0 / 3.0);
    let straddling = CornerParents {
        face: vec![[front as u32, front as u32, back as u32]],
        bary: vec![[inner, inner, inner]],
    };
    let t = transfer_layout(&straddling, coarse.faces(), &layout).unwrap();
    assert_eq!(t.rasterised(), &[false]);
}

#[test]
fn region_masks_both_ways() {
    let (m, layout) = seam_sphere(3);
    let nv = m.num_vertices();
    let region: Vec<bool> = m.positions().iter().map(|p| p.z > 0.2).collect();
    let opts = BakeOptions::square(128, 2);
    let mask = rasterise_vertex_mask(nv, m.faces(), &layout, &region, &opts).unwrap();
    assert!(mask.iter().any(|b| *b) && !mask.iter().all(|b| *b));
    // Write the mask as a PNG, read it back per vertex: vertices well inside the region
    // (and well outside) are classified as they were.
    let data: Vec<u16> = mask.iter().map(|&b| if b { 255 } else { 0 }).collect();
    let image = Image::new(128, 128, 1, 8, data).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mask.png");
    write_png(&path, &image).unwrap();
    let image = hc_geom::io::read_png(&path).unwrap();
    let back = vertex_mask_from_uv_mask(&image, 0, 0.5, nv, m.faces(), &layout).unwrap();
    let mut wrong = 0;
    for (v, p) in m.positions().iter().enumerate() {
        if (p.z - 0.2).abs() > 0.1 && back[v] != region[v] {
            wrong += 1;
        }
    }
    assert_eq!(wrong, 0);
    assert!(rasterise_vertex_mask(nv, m.faces(), &layout, &region[1..], &opts).is_err());
    assert!(vertex_mask_from_uv_mask(&image, 3, 0.5, nv, m.faces(), &layout).is_err());
}

#[test]
fn map_files_round_trip() {
    let (m, layout) = seam_sphere(2);
    let scaled = m.map_positions(|p| p * 1.05).unwrap();
    let baked = bake_offset_map(&m, &scaled, &layout, &BakeOptions::square(32, 2)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("map.npy");
    // `.npy` keeps the values whatever the units.
    write_map(&npy, &baked.map, 120.0).unwrap();
    assert_eq!(read_map(&npy, 120.0).unwrap(), baked.map);
    assert_eq!(read_map(&npy, WORKING_UNITS).unwrap(), baked.map);
    let png = dir.path().join("map.png");
    write_map(&png, &baked.map, 120.0).unwrap();
    let back = read_map(&png, 120.0).unwrap();
    let step = 40.0 / 65535.0 / 120.0;
    for (a, b) in back.data().iter().zip(baked.map.data()) {
        assert!((a - b).abs() <= step, "{a} vs {b}");
    }
    // The 6-channel training layout and back.
    let six = split_halves(&baked.map).unwrap();
    assert_eq!(six.shape(), [6, 32, 16]);
    assert_eq!(join_halves(&six).unwrap(), baked.map);
    let bad = dir.path().join("bad.npy");
    std::fs::write(&bad, b"not an npy").unwrap();
    assert!(read_map(&bad, WORKING_UNITS).is_err());
}

/// The one PNG map encoding: sample `s` is `s/65535·40 − 20` working units, for every
/// channel count a PNG holds; `.npy` float64 and `[H, W]` arrays read too; non-finite values
/// only through `read_map_with_holes`; errors name the file.
#[test]
fn map_reader_pins_the_official_png_encoding() {
    let dir = tempfile::tempdir().unwrap();
    let samples = [0u16, 1, 16384, 32768, 49151, 65535];
    for c in 1..=4u8 {
        let data: Vec<u16> = (0..6 * c as usize).map(|i| samples[i % 6]).collect();
        let png = dir.path().join(format!("c{c}.png"));
        hc_geom::io::write_png(
            &png,
            &hc_geom::io::Image::new(6, 1, c, 16, data.clone()).unwrap(),
        )
        .unwrap();
        let m = read_map(&png, WORKING_UNITS).unwrap();
        assert_eq!(m.shape(), [c as usize, 1, 6]);
        for (i, &s) in data.iter().enumerate() {
            let (x, k) = (i / c as usize, i % c as usize);
            let want = f64::from(s) / 65535.0 * 40.0 - 20.0;
            assert!(
                (f64::from(m.at(k, 0, x)) - want).abs() < 1e-5,
                "{s}: {}",
                m.at(k, 0, x)
            );
        }
        assert_eq!(m.at(0, 0, 0), -20.0);
        // In metres (120 working units each) the same file reads 120 times smaller.
        let metres = read_map(&png, 120.0).unwrap();
        for x in 0..6 {
            let want = (f64::from(data[x * c as usize]) / 65535.0 * 40.0 - 20.0) / 120.0;
            assert!((f64::from(metres.at(0, 0, x)) - want).abs() < 1e-7, "{x}");
        }
        // And writes back to the very same samples.
        let again = dir.path().join(format!("again{c}.png"));
        write_map(&again, &m, WORKING_UNITS).unwrap();
        assert_eq!(hc_geom::io::read_png(&again).unwrap().data, data);
    }
    // An 8-bit PNG is not a map.
    let eight = dir.path().join("eight.png");
    hc_geom::io::write_png(
        &eight,
        &hc_geom::io::Image::new(2, 1, 1, 8, vec![0, 255]).unwrap(),
    )
    .unwrap();
    assert!(
        read_map(&eight, WORKING_UNITS)
            .unwrap_err()
            .to_string()
            .contains("eight.png")
    );

    // float64 `[H, W]` reads as one channel.
    let f64_path = dir.path().join("grey.npy");
    let a =
        ndarray::ArrayD::from_shape_vec(vec![2, 3], vec![0.5f64, 1.0, 1.5, 2.0, 2.5, 3.0]).unwrap();
    hc_geom::io::write_npy(&f64_path, &a).unwrap();
    let m = read_map(&f64_path, WORKING_UNITS).unwrap();
    assert_eq!((m.shape(), m.at(0, 1, 2)), ([1, 2, 3], 3.0));

    // NaN: refused by read_map (naming the file), kept by read_map_with_holes.
    let holes = dir.path().join("holes.npy");
    let a = ndarray::ArrayD::from_shape_vec(vec![1, 1, 2], vec![1.0f32, f32::NAN]).unwrap();
    hc_geom::io::write_npy(&holes, &a).unwrap();
    let e = read_map(&holes, WORKING_UNITS).unwrap_err().to_string();
    assert!(e.contains("holes.npy") && e.contains("value 1"), "{e}");
    assert!(
        read_map_with_holes(&holes, WORKING_UNITS)
            .unwrap()
            .at(0, 0, 1)
            .is_nan()
    );
    let m = UvMap::new(1, 1, 2, vec![1.0, f32::NAN]).unwrap();
    assert!(write_map(dir.path().join("nan.png"), &m, WORKING_UNITS).is_err());

    // Unknown extensions and bad units are refused.
    let e = read_map(dir.path().join("m.tif"), WORKING_UNITS)
        .unwrap_err()
        .to_string();
    assert!(e.contains("m.tif"), "{e}");
    assert!(read_map(dir.path().join("c1.png"), 0.0).is_err());
    assert!(write_map(dir.path().join("m.txt"), &m, WORKING_UNITS).is_err());
}

#[test]
fn previews_have_the_requested_size_and_draw_seams() {
    let (m, layout) = seam_sphere(2);
    let img = preview_layout(m.num_vertices(), m.faces(), &layout, 64, 64).unwrap();
    assert_eq!((img.width, img.height, img.channels), (64, 64, 3));
    let red = img.data.chunks(3).filter(|p| p == &[255, 0, 0]).count();
    assert!(red > 20, "{red} seam pixels");
    let baked = bake_offset_map(
        &m,
        &m.map_positions(|p| p * 1.1).unwrap(),
        &layout,
        &BakeOptions::square(32, 1),
    )
    .unwrap();
    let img = preview_map(&baked.map).unwrap();
    assert_eq!((img.width, img.height), (32, 32));
}

// ---------------------------------------------------------------- FLAME reference data

fn flame(test: &str) -> Option<(TriMesh, UvLayout, UvLayout)> {
    let dir = hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), test)?;
    let mesh = hc_geom::io::read_obj(dir.join("flame_uv_mod.obj")).unwrap();
    let (custom, faces) = read_layout_obj(dir.join("flame_uv_mod.obj")).unwrap();
    assert_eq!(faces, mesh.faces());
    let standard = read_layout_npy(dir.join("flame_triangle_uvs.npy")).unwrap();
    assert_eq!(standard.num_faces(), 9976);
    Some((mesh, custom, standard))
}

#[test]
fn flame_layouts_load_with_seams() {
    let Some((mesh, custom, standard)) = flame("flame_layouts_load_with_seams") else {
        return;
    };
    let nv = mesh.num_vertices();
    for (name, l) in [("custom", &custom), ("standard", &standard)] {
        let seams = seam_vertices(nv, mesh.faces(), l, SEAM_TOLERANCE).unwrap();
        let n = seams.iter().filter(|s| **s).count();
        eprintln!("FLAME {name} layout: {n} seam vertices of {nv}");
        assert!(n > 0 && n < nv / 2);
    }
    // Custom layout: no triangle straddles u = 0.5.
    for c in custom.corner_uvs() {
        let left = c.iter().filter(|uv| uv.x < 0.5).count();
        assert!(left == 0 || left == 3);
    }
}

#[test]
fn flame_level2_linear_field_in_the_custom_layout() {
    let Some((mesh, custom, standard)) = flame("flame_level2_linear_field_in_the_custom_layout")
    else {
        return;
    };
    let (sub, parents) =
        subdivide_with_parents(&mesh, &SubdivisionParams::Uniform { levels: 2 }).unwrap();
    let dense = sub.mesh;
    let dense_custom = transfer_layout(&parents, mesh.faces(), &custom).unwrap();
    let dense_standard = transfer_layout(&parents, mesh.faces(), &standard).unwrap();
    assert_eq!(dense_custom.num_excluded(), 0);
    assert_eq!(dense_standard.num_excluded(), 0);
    let r = linear_field(&dense, &dense_custom, 1024, 8);
    eprintln!(
        "FLAME level 2 ({} vertices), custom layout, 1024², padding 8: {r:?}",
        dense.num_vertices()
    );
    // Offsets are 10% of positions (~0.01 m). Away from seams the error is the bilinear
    // one (texel × the jump of the UV gradient between faces), largest at mesh boundaries
    // (eye sockets) where the UV is most compressed; seams are bounded likewise.
    assert!(r.median_rel_away < 1e-2, "{r:?}");
    assert!(r.max_rel_away < 0.15, "{r:?}");
    assert!(r.max_rel_seam < 0.05, "{r:?}");
    assert!(r.seam_max_difference < 3e-4, "{r:?}");
    // Only the eyeballs (two eyes on one disc, each folded front-on-back) read foreign
    // texels; the rest of the head does not.
    assert!(r.overlapped < dense.num_vertices() / 5, "{r:?}");
}

/// The official stage-1 mask (standard layout) read per vertex: the scalp is mostly free,
/// the face and the ears are frozen; rasterising that vertex mask back into the standard
/// layout agrees with the PNG on most covered texels.
#[test]
fn flame_stage1_mask_per_vertex_and_back() {
    let test = "flame_stage1_mask_per_vertex_and_back";
    let Some((mesh, _, standard)) = flame(test) else {
        return;
    };
    let dir = hc_geom::testdata::flame_dir(env!("CARGO_MANIFEST_DIR")).unwrap();
    let image =
        hc_geom::io::read_png(dir.join("flame_uv_mask_stage1_allowed_no_face.png")).unwrap();
    let nv = mesh.num_vertices();
    let free = vertex_mask_from_uv_mask(&image, 0, 0.5, nv, mesh.faces(), &standard).unwrap();
    let regions =
        hc_geom::mesh::VertexRegions::load_json(dir.join("flame_regions.json"), nv).unwrap();
    let share = |name: &str| {
        let idx = regions.require(name).unwrap();
        idx.iter().filter(|&&v| free[v as usize]).count() as f64 / idx.len() as f64
    };
    let (scalp, face, ear) = (share("scalp"), share("face"), share("left_ear"));
    eprintln!("stage-1 mask: free share of scalp {scalp:.3}, face {face:.3}, left ear {ear:.3}");
    assert!(scalp > 0.7 && face < 0.1 && ear < 0.1);
    let (w, h) = (image.width as usize, image.height as usize);
    let back = rasterise_vertex_mask(
        nv,
        mesh.faces(),
        &standard,
        &free,
        &BakeOptions {
            width: w,
            height: h,
            padding: 0,
        },
    )
    .unwrap();
    let png = image.channel_f32(0).unwrap();
    let cover = split_seams(nv, mesh.faces(), &standard, SEAM_TOLERANCE)
        .and_then(|m| rasterise(&m, w, h))
        .unwrap()
        .mask();
    let (mut agree, mut total) = (0usize, 0usize);
    for i in 0..w * h {
        if cover[i] {
            total += 1;
            agree += usize::from(back[i] == (png[i] >= 0.5));
        }
    }
    let frac = agree as f64 / total as f64;
    eprintln!("stage-1 mask round trip: {frac:.4} of {total} covered texels agree");
    assert!(frac > 0.95, "{frac}");
}
