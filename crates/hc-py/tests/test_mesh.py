"""Mesh IO, built-in meshes and surface sampling."""

import numpy as np
import pytest

import headcraft as hc


def square():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return v, f


@pytest.mark.parametrize("ext", ["obj", "ply"])
def test_round_trip(tmp_path, ext):
    v, f = hc.icosphere(1)
    path = tmp_path / f"mesh.{ext}"
    hc.write_mesh(path, v, f)
    v2, f2 = hc.read_mesh(path)
    assert v2.dtype == np.float32 and v2.shape == v.shape
    assert f2.dtype == np.int64
    np.testing.assert_allclose(v2, v, atol=1e-6)
    np.testing.assert_array_equal(f2, f)


def test_obj_uvs_round_trip(tmp_path):
    v, f = hc.icosphere(1)
    uv = hc.hemisphere_uvs(v, f)
    assert uv.shape == (len(f), 3, 2)
    path = tmp_path / "uv.obj"
    hc.write_mesh(path, v, f, uv)
    _, _, uv2 = hc.read_mesh(path, uvs=True)
    np.testing.assert_allclose(uv2, uv, atol=1e-6)
    hc.write_mesh(tmp_path / "plain.ply", v, f)
    _, _, none = hc.read_mesh(tmp_path / "plain.ply", uvs=True)
    assert none is None


def test_accepts_float32_float64_strided_and_lists(tmp_path):
    v, f = square()
    wide = np.zeros((4, 6))
    wide[:, ::2] = v  # a non-contiguous (4, 3) view
    for verts in [v, v.astype(np.float32), wide[:, ::2], np.asfortranarray(v), v.tolist()]:
        hc.write_mesh(tmp_path / "s.obj", verts, f.astype(np.int32))
        v2, f2 = hc.read_mesh(tmp_path / "s.obj")
        np.testing.assert_allclose(v2, v)
        np.testing.assert_array_equal(f2, f)


def test_missing_file_is_oserror(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        hc.read_mesh(tmp_path / "absent.obj")
    assert "absent.obj" in str(e.value)


def test_unwritable_path_is_oserror(tmp_path):
    v, f = square()
    (tmp_path / "a_file").write_text("")
    with pytest.raises(OSError) as e:
        hc.write_mesh(tmp_path / "a_file" / "m.obj", v, f)
    assert "a_file" in str(e.value)


def test_malformed_file_is_valueerror(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    with pytest.raises(ValueError, match="bad.obj"):
        hc.read_mesh(path)
    path = tmp_path / "mesh.xyz"
    path.write_text("")
    with pytest.raises(ValueError):
        hc.read_mesh(path)


@pytest.mark.parametrize(
    "verts, faces, word",
    [
        (np.zeros((4, 2)), np.array([[0, 1, 2]]), "vertices"),
        (np.zeros((4, 3)), np.array([[0, 1]]), "faces"),
        (np.zeros((4, 3)), np.array([[0, 1, 7]]), "faces"),
        (np.zeros((4, 3)), np.array([[0, 1, -1]]), "faces"),
        (np.zeros((4, 3)), np.array([[0.0, 1.0, 2.0]]), "faces"),
        (np.full((4, 3), np.nan), np.array([[0, 1, 2]]), "vertices"),
        ("not an array", np.array([[0, 1, 2]]), "vertices"),
    ],
)
def test_bad_input_names_the_argument(tmp_path, verts, faces, word):
    with pytest.raises(ValueError, match=word):
        hc.write_mesh(tmp_path / "x.obj", verts, faces)


def test_icosphere_is_unit_sphere():
    v, f = hc.icosphere(2)
    assert v.shape == (162, 3) and f.shape == (320, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-6)
    with pytest.raises(ValueError):
        hc.icosphere(50)


def test_sample_surface_on_sphere():
    v, f = hc.icosphere(3)
    p, n = hc.sample_surface(v.astype(np.float64), f, 2000, seed=3)
    assert p.shape == (2000, 3) and p.dtype == np.float64
    r = np.linalg.norm(p, axis=1)
    assert r.max() <= 1.0 + 1e-6 and r.min() > 0.99  # on the inscribed polyhedron
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    assert (np.sum(n * p, axis=1) > 0).all()  # outward
    p2, _ = hc.sample_surface(v, f, 2000, seed=3)
    np.testing.assert_allclose(p2, p, atol=1e-6)  # seeded
    assert abs(p.mean(0)).max() < 0.05  # area-uniform over a symmetric surface
    with pytest.raises(ValueError, match="n must be"):
        hc.sample_surface(v, f, 10**9)
