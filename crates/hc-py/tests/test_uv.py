"""UV bake and sample."""

import numpy as np
import pytest

import headcraft as hc


def bilinear(m, uv):
    """Reference bilinear lookup: texel (row, col) centred at ((col+½)/W, 1−(row+½)/H),
    coordinates clamped to the border texels."""
    c, h, w = m.shape
    x = uv[:, 0] * w - 0.5
    y = (1 - uv[:, 1]) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    tx, ty = x - x0, y - y0
    xa, xb = np.clip(x0, 0, w - 1).astype(int), np.clip(x0 + 1, 0, w - 1).astype(int)
    ya, yb = np.clip(y0, 0, h - 1).astype(int), np.clip(y0 + 1, 0, h - 1).astype(int)
    top = m[:, ya, xa] * (1 - tx) + m[:, ya, xb] * tx
    bottom = m[:, yb, xa] * (1 - tx) + m[:, yb, xb] * tx
    return (top * (1 - ty) + bottom * ty).T


def test_sample_matches_bilinear_reference(rng):
    m = rng.random((2, 7, 9))
    uv = rng.uniform(-0.1, 1.1, (300, 2))
    out = hc.uv_sample(m, uv)
    assert out.shape == (300, 2) and out.dtype == np.float64
    np.testing.assert_allclose(out, bilinear(m, uv), atol=1e-5)
    # Texel centres read the texel itself.
    centre = np.array([[(3 + 0.5) / 9, 1 - (2 + 0.5) / 7]])
    np.testing.assert_allclose(hc.uv_sample(m.astype(np.float32), centre)[0], m[:, 2, 3], atol=1e-6)


def test_bake_constant_and_coverage():
    v, f = hc.icosphere(2)
    uv = hc.hemisphere_uvs(v, f)
    values = np.full((len(v), 1), 3.0, dtype=np.float32)
    m, covered = hc.uv_bake(values, f, uv, 64, 64, padding=0)
    assert m.shape == (1, 64, 64) and covered.shape == (64, 64) and covered.dtype == bool
    np.testing.assert_allclose(m[0][covered], 3.0, atol=1e-6)
    np.testing.assert_array_equal(m[0][~covered], 0.0)
    # Two discs of radius 0.22 (in [0, 1]² UV) cover about 2·π·0.22² of the map.
    assert covered.mean() == pytest.approx(2 * np.pi * 0.22**2, rel=0.1)


def test_bake_then_sample_recovers_vertex_values():
    v, f = hc.icosphere(3)
    uv = hc.hemisphere_uvs(v, f)
    m, _ = hc.uv_bake(v, f, uv, 256, 256, padding=2)
    back = hc.uv_sample_vertices(m, f, uv, len(v))
    assert back.shape == v.shape
    err = np.abs(back - v)
    assert err.mean() < 5e-3 and err.max() < 5e-2


def test_uv_bad_input():
    v, f = hc.icosphere(1)
    uv = hc.hemisphere_uvs(v, f)
    with pytest.raises(ValueError, match="uvs"):
        hc.uv_bake(v, f, uv[:, :, 0], 8, 8)
    with pytest.raises(ValueError, match="height"):
        hc.uv_bake(v, f, uv, 0, 8)
    with pytest.raises(ValueError, match="values"):
        hc.uv_bake(v[:, 0], f, uv, 8, 8)
    with pytest.raises(ValueError, match="faces"):
        hc.uv_bake(v[:10], f, uv, 8, 8)
    with pytest.raises(ValueError, match="2\\^30"):
        hc.uv_bake(np.zeros((len(v), 8)), f, uv, 16384, 16384)
    with pytest.raises(ValueError, match="map"):
        hc.uv_sample(np.zeros((4, 4)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="uvs"):
        hc.uv_sample(np.zeros((1, 4, 4)), np.zeros((1, 3)))
