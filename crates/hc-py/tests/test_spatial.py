"""Nearest neighbours against SciPy's cKDTree, closest points against closed forms."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import headcraft as hc


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_nearest_matches_ckdtree(rng, dtype):
    pts = rng.random((2000, 3)).astype(dtype)
    q = rng.random((500, 3)).astype(dtype)
    d2, idx = hc.nearest_neighbors(pts, q)
    assert d2.shape == (500,) and idx.dtype == np.int64 and d2.dtype == dtype
    ref_d, ref_i = cKDTree(pts).query(q)
    np.testing.assert_array_equal(idx, ref_i)
    # Distances are computed in float32 whatever the input precision.
    np.testing.assert_allclose(d2, ref_d**2, rtol=1e-4, atol=1e-9)


def test_knn_matches_ckdtree(rng):
    pts = rng.random((1000, 3))
    q = rng.random((200, 3))[::2]  # strided rows
    index = hc.PointIndex(pts)
    assert len(index) == 1000
    d2, idx = index.query(q, k=5)
    ref_d, ref_i = cKDTree(pts).query(q, k=5)
    assert idx.shape == (100, 5)
    np.testing.assert_array_equal(idx, ref_i)
    np.testing.assert_allclose(d2, ref_d**2, rtol=1e-4, atol=1e-9)


def test_nearest_bad_input(rng):
    pts = rng.random((10, 3))
    with pytest.raises(ValueError, match="points"):
        hc.PointIndex(pts[:, :2])
    with pytest.raises(ValueError, match="queries"):
        hc.nearest_neighbors(pts, np.zeros((3, 4)))
    with pytest.raises(ValueError, match="k"):
        hc.nearest_neighbors(pts, pts, k=11)
    with pytest.raises(ValueError):
        hc.PointIndex(np.zeros((0, 3)))


def test_closest_points_on_a_square(rng):
    # The square [0, 1]² in z = 0: the closest point is the clamped projection.
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    q = rng.uniform(-1, 2, (400, 3))
    p, d2, face, bary = hc.closest_points(v, f, q)
    expect = np.stack([q[:, 0].clip(0, 1), q[:, 1].clip(0, 1), np.zeros(400)], 1)
    np.testing.assert_allclose(p, expect, atol=1e-5)
    np.testing.assert_allclose(d2, ((q - expect) ** 2).sum(1), rtol=1e-4, atol=1e-6)
    # Barycentrics reproduce the point on the reported face.
    np.testing.assert_allclose(np.einsum("qk,qkc->qc", bary, v[f[face]]), p, atol=1e-5)
    assert ((bary >= -1e-6) & (np.abs(bary.sum(1) - 1) < 1e-5)[:, None]).all()


def test_closest_points_on_a_sphere(rng):
    v, f = hc.icosphere(4)
    index = hc.MeshIndex(v, f)
    assert len(index) == len(f)
    q = rng.normal(size=(300, 3))
    q *= (rng.uniform(0.9, 1.1, 300) / np.linalg.norm(q, axis=1))[:, None]
    p, d2, face, bary = index.closest_points(q)
    # Near the surface of a polyhedron within 0.3 % of the unit sphere, the closest point is
    # close to the radial one.
    radial = q / np.linalg.norm(q, axis=1, keepdims=True)
    np.testing.assert_allclose(p, radial, atol=1e-2)
    np.testing.assert_allclose(np.einsum("qk,qkc->qc", bary, v[f[face]]), p, atol=1e-5)
    # No vertex (a surface point) is closer than the closest point.
    vd2 = ((q[:, None] - v[None]) ** 2).sum(-1).min(1)
    assert (d2 <= vd2 + 1e-6).all()


def test_long_calls_release_the_gil(rng):
    # While a query runs in a worker thread, this thread keeps running Python: no gap in
    # its loop comes near the length of the call (a held GIL would stall it throughout).
    import threading
    import time

    pts = rng.random((300_000, 3))
    span = {}

    def work():
        t0 = time.perf_counter()
        hc.nearest_neighbors(pts, pts)
        span["t"] = (t0, time.perf_counter())

    worker = threading.Thread(target=work)
    worker.start()
    stamps = []
    while worker.is_alive():
        stamps.append(time.perf_counter())
    worker.join()
    t0, t1 = span["t"]
    inside = [s for s in stamps if t0 <= s <= t1]
    gaps = np.diff([t0, *inside, t1])
    assert len(inside) > 0 and gaps.max() < 0.5 * (t1 - t0), (gaps.max(), t1 - t0)
