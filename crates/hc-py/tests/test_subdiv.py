"""Butterfly subdivision and its coarse -> fine operator."""

import numpy as np
import pytest
import scipy.sparse

import headcraft as hc


def grid(n=5):
    xs, ys = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], 1)
    f = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
            f += [[a, b, c], [a, c, d]]
    return v, np.array(f)


def unique_edges(f):
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def test_uniform_counts_and_operator():
    v, f = hc.icosphere(0)
    v = v.astype(np.float64)
    v2, f2, op = hc.subdivide_uniform(v, f, levels=1)
    assert v2.shape == (12 + 30, 3) and f2.shape == (80, 3)
    assert v2.dtype == np.float64
    s = scipy.sparse.coo_array(*op).tocsr()
    assert s.shape == (42, 12)
    np.testing.assert_allclose(s.sum(axis=1), 1.0, atol=1e-6)  # affine combinations
    np.testing.assert_allclose(s[:12].toarray(), np.eye(12), atol=0)  # interpolating
    np.testing.assert_allclose(s @ v, v2, atol=1e-12)
    np.testing.assert_allclose(hc.operator_matrix(op).toarray(), s.toarray())
    # Each new vertex lies near the midpoint of its edge, pushed outward on the sphere.
    r = np.linalg.norm(v2[12:], axis=1)
    assert (r > np.linalg.norm(v[unique_edges(f)].mean(1), axis=1).min()).all()


def test_uniform_preserves_planes_and_affine_maps():
    v, f = grid()
    v2, f2, op = hc.subdivide_uniform(v, f, levels=2)
    assert len(f2) == 16 * len(f)
    np.testing.assert_allclose(v2[:, 2], 0.0, atol=1e-7)  # a plane stays a plane
    a = np.array([[1.0, 0.2, 0.0], [0.0, 0.7, 0.3], [0.1, 0.0, 1.5]])
    t = np.array([0.3, -1.0, 2.0])
    w2, g2, op_w = hc.subdivide_uniform(v @ a.T + t, f, levels=2)
    np.testing.assert_array_equal(g2, f2)
    np.testing.assert_allclose(w2, v2 @ a.T + t, atol=1e-5)  # affine invariance


def test_adaptive_splits_only_long_edges():
    v, f = hc.icosphere(1)
    lengths = np.linalg.norm(np.diff(v[unique_edges(f)], axis=1)[:, 0], axis=1)
    v2, f2, _ = hc.subdivide_adaptive(v, f, max_edge=lengths.max() * 1.01, iterations=3)
    assert len(v2) == len(v) and len(f2) == len(f)
    threshold = np.median(lengths)
    v3, f3, op = hc.subdivide_adaptive(v, f, max_edge=threshold, iterations=1)
    long_edges = (lengths > threshold).sum()
    assert len(v) < len(v3) and len(v3) - len(v) >= long_edges
    s = hc.operator_matrix(op)
    np.testing.assert_allclose(s @ v.astype(np.float64), v3, atol=1e-6)
    assert v3.dtype == np.float32


def test_subdivision_bad_input():
    v, f = hc.icosphere(0)
    with pytest.raises(ValueError):
        hc.subdivide_uniform(v, f, levels=9)
    with pytest.raises(ValueError, match="faces"):
        hc.subdivide_uniform(v, f[:, :2])
    with pytest.raises(ValueError):
        hc.subdivide_adaptive(v, f, max_edge=-1.0)
