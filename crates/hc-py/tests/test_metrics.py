"""PointFlow metrics against brute-force numpy definitions."""

import numpy as np
import pytest

import headcraft as hc


def cd(a, b):
    d2 = ((a[:, None] - b[None]) ** 2).sum(-1)
    return d2.min(1).mean() + d2.min(0).mean()


def matrix(xs, ys):
    return np.array([[cd(x, y) for y in ys] for x in xs])


def clouds(rng, n, scale):
    return [rng.normal(size=(120, 3)) * scale + rng.normal(size=3) * 0.1 for _ in range(n)]


def test_chamfer_matrix(rng):
    a, b = clouds(rng, 3, 1.0), clouds(rng, 4, 1.2)
    np.testing.assert_allclose(hc.chamfer_matrix(a, b), matrix(a, b), rtol=1e-5)


def test_distribution_metrics_match_definitions(rng):
    gen, ref = clouds(rng, 5, 1.0), clouds(rng, 6, 1.3)
    out = hc.distribution_metrics(gen, ref, normalization="metres", jsd_resolution=8)
    gr, gg, rr = matrix(gen, ref), matrix(gen, gen), matrix(ref, ref)
    np.testing.assert_allclose(out["gen_ref"], gr, rtol=1e-5)
    assert out["mmd"] == pytest.approx(gr.min(0).mean(), rel=1e-5)
    assert out["cov"] == pytest.approx(len(set(gr.argmin(1))) / len(ref))
    np.fill_diagonal(gg, np.inf)
    np.fill_diagonal(rr, np.inf)
    correct = (gg.min(1) <= gr.min(1)).sum() + (rr.min(1) <= gr.min(0)).sum()
    assert out["nna"] == pytest.approx(correct / (len(gen) + len(ref)))
    # JSD of the occupancy histograms in the reference's bounding cube grown by 10 %.
    pts = np.concatenate(ref).astype(np.float32)
    lo, hi = pts.min(0), pts.max(0)
    side = (hi - lo).max() * 1.1
    corner = 0.5 * (lo + hi) - 0.5 * side

    def hist(cs):
        q = np.floor((np.concatenate(cs).astype(np.float32) - corner) / side * 8).clip(0, 7)
        keys = (q[:, 0] * 8 + q[:, 1]) * 8 + q[:, 2]
        h = np.bincount(keys.astype(int), minlength=512).astype(float)
        return h / h.sum()

    p, q = hist(gen), hist(ref)
    m = 0.5 * (p + q)

    def kl(a, b):
        nz = a > 0
        return (a[nz] * np.log2(a[nz] / b[nz])).sum()

    assert out["jsd"] == pytest.approx(0.5 * kl(p, m) + 0.5 * kl(q, m), abs=1e-6)


def test_identical_sets(rng):
    ref = clouds(rng, 4, 1.0)
    out = hc.distribution_metrics(ref, ref)
    assert out["mmd"] == 0.0 and out["cov"] == 1.0 and out["jsd"] == 0.0
    assert out["nna"] <= 0.5  # copies: each cloud's nearest is its twin


def test_metrics_bad_input(rng):
    ref = clouds(rng, 3, 1.0)
    with pytest.raises(ValueError, match="reference"):
        hc.distribution_metrics(ref, ref[:1])
    with pytest.raises(ValueError, match=r"generated\[1\]"):
        hc.distribution_metrics([ref[0], np.zeros((5, 2))], ref)
    with pytest.raises(ValueError, match="normalization"):
        hc.distribution_metrics(ref, ref, normalization="inches")
