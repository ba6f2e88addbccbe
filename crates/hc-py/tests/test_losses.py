"""Losses and their gradients against brute-force numpy and central differences."""

import numpy as np
import pytest

import headcraft as hc
from conftest import brute_nearest


def brute_chamfer(x, y, direction="both", reduction="mean", squared=True, max_dist2=None,
                  x_mask=None, y_mask=None, x_normals=None, y_normals=None,
                  max_normal_deviation=None, eps=1e-12):
    """Value and gradients of the (pruned, masked) Chamfer distance, brute force."""
    value, gx, gy = 0.0, np.zeros_like(x), np.zeros_like(y)

    def side(a, b, mask, na, nb, ga, gb):
        idx, d2 = brute_nearest(b, a)
        keep = np.ones(len(a), bool)
        if max_dist2 is not None:
            keep &= d2 < max_dist2
        if max_normal_deviation is not None:
            ua = na / np.linalg.norm(na, axis=1, keepdims=True)
            ub = nb[idx] / np.linalg.norm(nb[idx], axis=1, keepdims=True)
            keep &= 1 - np.abs((ua * ub).sum(1)) < max_normal_deviation
        if mask is not None:
            keep &= mask
        w = keep.astype(float)
        denom = max(w.sum(), np.finfo(np.float32).tiny) if reduction == "mean" else 1.0
        diff = a - b[idx]
        if squared:
            d, dd = d2, 2 * diff
        else:
            r = np.sqrt(d2 + eps**2)
            d, dd = r - eps, diff / r[:, None]
        g = w[:, None] * dd / denom
        ga += g
        np.add.at(gb, idx, -g)
        return (w * d).sum() / denom

    if direction in ("both", "x_to_y"):
        value += side(x, y, x_mask, x_normals, y_normals, gx, gy)
    if direction in ("both", "y_to_x"):
        value += side(y, x, y_mask, y_normals, x_normals, gy, gx)
    return value, gx, gy


@pytest.mark.parametrize("dtype, tol", [(np.float64, 1e-10), (np.float32, 2e-5)])
def test_chamfer_matches_brute_force(rng, dtype, tol):
    x = rng.random((300, 3)).astype(dtype)
    y = rng.random((200, 3)).astype(dtype)
    v, gx, gy = hc.chamfer(x, y)
    assert isinstance(v, float) and gx.dtype == dtype and gy.shape == (200, 3)
    rv, rgx, rgy = brute_chamfer(x.astype(np.float64), y.astype(np.float64))
    assert v == pytest.approx(rv, rel=tol)
    np.testing.assert_allclose(gx, rgx, rtol=tol * 10, atol=tol * 1e-2)
    np.testing.assert_allclose(gy, rgy, rtol=tol * 10, atol=tol * 1e-2)


@pytest.mark.parametrize(
    "options",
    [
        dict(direction="x_to_y"),
        dict(direction="y_to_x", reduction="sum"),
        dict(squared=False),
        dict(max_dist2=0.004),
        dict(reduction="sum", max_dist2=0.002),
    ],
)
def test_chamfer_options(rng, options):
    x = rng.random((150, 3))
    y = rng.random((120, 3))
    v, gx, gy = hc.chamfer(x, y, **options)
    rv, rgx, rgy = brute_chamfer(x, y, **options)
    assert v == pytest.approx(rv, rel=1e-9)
    np.testing.assert_allclose(gx, rgx, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(gy, rgy, rtol=1e-8, atol=1e-12)


def test_chamfer_masks_and_normal_pruning(rng):
    x = rng.random((100, 3))
    y = rng.random((80, 3))
    xm = rng.random(100) < 0.6
    ym = rng.random(80) < 0.5
    xn = rng.normal(size=(100, 3))
    yn = rng.normal(size=(80, 3))
    opts = dict(x_mask=xm, y_mask=ym, x_normals=xn, y_normals=yn, max_normal_deviation=0.5)
    v, gx, gy = hc.chamfer(x, y, **opts)
    rv, rgx, rgy = brute_chamfer(x, y, **opts)
    assert v == pytest.approx(rv, rel=1e-9)
    np.testing.assert_allclose(gx, rgx, atol=1e-12)
    np.testing.assert_allclose(gy, rgy, atol=1e-12)
    # Masked-out points get no gradient from their own direction.
    _, gx_only, _ = hc.chamfer(x, y, direction="x_to_y", x_mask=xm)
    assert np.all(gx_only[~xm] == 0)


def test_chamfer_gradient_matches_central_differences(rng):
    x = rng.random((40, 3))
    y = rng.random((30, 3))
    _, gx, gy = hc.chamfer(x, y, max_dist2=0.05)
    h = 1e-6
    for arr, g in ((x, gx), (y, gy)):
        for i, c in [(0, 0), (5, 2), (17, 1), (29, 0)]:
            arr[i, c] += h
            up = hc.chamfer(x, y, max_dist2=0.05)[0]
            arr[i, c] -= 2 * h
            down = hc.chamfer(x, y, max_dist2=0.05)[0]
            arr[i, c] += h
            assert g[i, c] == pytest.approx((up - down) / (2 * h), rel=1e-5, abs=1e-9)


def test_chamfer_bad_input(rng):
    x = rng.random((10, 3))
    with pytest.raises(ValueError, match="y"):
        hc.chamfer(x, x[:, :2])
    with pytest.raises(ValueError, match="x_mask"):
        hc.chamfer(x, x, x_mask=np.ones(9, bool))
    with pytest.raises(ValueError, match="x_mask"):
        hc.chamfer(x, x, x_mask=np.ones(10))
    with pytest.raises(ValueError, match="reduction"):
        hc.chamfer(x, x, reduction="none")
    with pytest.raises(ValueError, match="direction"):
        hc.chamfer(x, x, direction="sideways")
    with pytest.raises(ValueError, match="normals"):
        hc.chamfer(x, x, max_normal_deviation=0.5)
    with pytest.raises(ValueError, match="max_dist2"):
        hc.chamfer(x, x, max_dist2=float("nan"))
    with pytest.raises(ValueError, match="x"):
        hc.chamfer(np.zeros((0, 3)), x)


SQUARE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
SQUARE_F = np.array([[0, 1, 2], [0, 2, 3]])


def test_point_to_surface_closed_form(rng):
    q = rng.uniform(-0.5, 1.5, (200, 3))
    c = np.stack([q[:, 0].clip(0, 1), q[:, 1].clip(0, 1), np.zeros(200)], 1)
    v, g = hc.point_to_surface(q, SQUARE_V, SQUARE_F)
    assert v == pytest.approx(((q - c) ** 2).sum(1).mean(), rel=1e-5)
    np.testing.assert_allclose(g, 2 * (q - c) / 200, atol=1e-7)
    w = rng.random(200)
    vs, gs = hc.point_to_surface(q, SQUARE_V, SQUARE_F, reduction="sum", weights=w)
    assert vs == pytest.approx((w * ((q - c) ** 2).sum(1)).sum(), rel=1e-5)
    np.testing.assert_allclose(gs, 2 * w[:, None] * (q - c), atol=1e-6)


def test_surface_to_points_gradient(rng):
    # Samples above the interior of the square: distance to the plane, moved by the vertices.
    s = np.concatenate([rng.uniform(0.1, 0.9, (50, 2)), rng.uniform(0.1, 0.5, (50, 1))], 1)
    verts = SQUARE_V.copy()
    verts[:, 2] = [0.0, 0.01, -0.02, 0.015]
    v, g = hc.surface_to_points(s, verts, SQUARE_F)
    assert g.shape == (4, 3)
    h = 1e-6
    for i in range(4):
        for c in range(3):
            verts[i, c] += h
            up = hc.surface_to_points(s, verts, SQUARE_F)[0]
            verts[i, c] -= 2 * h
            down = hc.surface_to_points(s, verts, SQUARE_F)[0]
            verts[i, c] += h
            assert g[i, c] == pytest.approx((up - down) / (2 * h), rel=1e-3, abs=1e-7)


def numeric_gradient(f, x, h=1e-6):
    g = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        x[idx] += h
        up = f(x)
        x[idx] -= 2 * h
        down = f(x)
        x[idx] += h
        g[idx] = (up - down) / (2 * h)
    return g


def test_edge_loss_formula_and_gradient(rng):
    v, f = hc.icosphere(1)
    d = rng.normal(size=v.shape)
    value, grad = hc.edge_loss(d, f)
    ref = sum(((d[f[:, j]] - d[f[:, i]]) ** 2).sum(1).mean() for i, j in [(0, 1), (1, 2), (2, 0)])
    assert value == pytest.approx(ref, rel=1e-10)
    np.testing.assert_allclose(grad, numeric_gradient(lambda x: hc.edge_loss(x, f)[0], d),
                               rtol=1e-5, atol=1e-8)
    vs, _ = hc.edge_loss(d, f, reduction="sum")
    assert vs == pytest.approx(ref * len(f), rel=1e-10)


def test_laplacian_loss_formula_and_gradient(rng):
    v, f = hc.icosphere(1)
    d = rng.normal(size=v.shape)
    n = len(v)
    a = np.zeros((n, n))
    for i, j in [(0, 1), (1, 2), (2, 0)]:
        a[f[:, i], f[:, j]] = 1
        a[f[:, j], f[:, i]] = 1
    lap = a / a.sum(1, keepdims=True) - np.eye(n)
    value, grad = hc.laplacian_loss(d, f)
    # hc-geom keeps the 1/degree weights in float32, hence the float32-level tolerance.
    assert value == pytest.approx(np.linalg.norm(lap @ d) / n, rel=1e-7)
    np.testing.assert_allclose(grad, numeric_gradient(lambda x: hc.laplacian_loss(x, f)[0], d),
                               rtol=1e-5, atol=1e-8)
    # Finite gradient at zero offsets (the usual initialisation).
    _, g0 = hc.laplacian_loss(np.zeros_like(d), f)
    assert np.isfinite(g0).all()


def test_loss_bad_input():
    v, f = hc.icosphere(0)
    with pytest.raises(ValueError, match="offsets"):
        hc.edge_loss(np.zeros((12, 2)), f)
    with pytest.raises(ValueError, match="faces"):
        hc.laplacian_loss(np.zeros((5, 3)), f)
    with pytest.raises(ValueError, match="weights"):
        hc.point_to_surface(np.zeros((3, 3)), SQUARE_V, SQUARE_F, weights=np.ones(4))
