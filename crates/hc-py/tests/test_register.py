"""The two-stage registration and its configuration."""

import numpy as np
import pytest

import headcraft as hc


def small_config(iterations=100):
    config = hc.RegistrationConfig()
    config.stage1.iterations = iterations
    config.stage2.iterations = 60
    config.stage2.learning_rate = 3e-3  # the paper's 3e-4 is tuned for 1000 iterations
    return config


def sphere_pair():
    """A template sphere of radius 0.1 m (642 vertices) and a scan of a sphere with a cap
    bulge of up to 15 mm ("hair"), tessellated differently (2562 vertices, rotated)."""
    tv, tf = hc.icosphere(3)
    sv, sf = hc.icosphere(4)
    c, s = np.cos(0.4), np.sin(0.4)
    n = sv.astype(np.float64) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]).T
    cap = 0.015 * np.clip(n[:, 2], 0, None) ** 2
    return 0.1 * tv.astype(np.float64), tf, n * (0.1 + cap)[:, None], sf


def surface_error(v, sv, sf):
    """Mean distance of the vertices `v` to the scan surface."""
    return np.sqrt(hc.closest_points(sv, sf, v)[1]).mean()


def test_config_defaults_are_the_paper():
    c = hc.RegistrationConfig()
    assert c.working_scale == 120.0
    assert c.stages == "both" and c.data_term == "chamfer" and c.normal_offsets == "scalar"
    assert (c.stage1.iterations, c.stage1.learning_rate) == (1000, 3e-2)
    assert (c.stage1.chamfer_weight, c.stage1.edge_weight, c.stage1.laplacian_weight) == (
        2000.0, 200000.0, 10000.0)
    assert (c.stage2.learning_rate, c.stage2.chamfer_weight, c.stage2.edge_weight) == (
        3e-4, 20000.0, 20000.0)
    assert c.stage1.max_dist2 == 3.0 and c.stage2.max_dist2 == 1.0
    assert c.unfold_rounds == 8  # the fold-over repair, not in the paper (0 turns it off)
    assert (c.stage1.search, c.stage2.search) == ("cold", "tracked")
    c.stage1.iterations = 7  # the attribute is the config's own object
    assert c.stage1.iterations == 7
    c.stage2 = hc.StageConfig(1)
    assert c.stage2.learning_rate == 3e-2
    assert "RegistrationConfig" in repr(c)


def test_config_validation():
    c = hc.RegistrationConfig()
    c.stages = "three"
    with pytest.raises(ValueError, match="stages"):
        c.validate()
    c = hc.RegistrationConfig()
    c.stage1.learning_rate = -1.0
    with pytest.raises(ValueError, match="learning_rate"):
        c.validate()
    c = hc.RegistrationConfig()
    c.unfold_rounds = 65
    with pytest.raises(ValueError, match="unfold_rounds"):
        c.validate()
    c = hc.RegistrationConfig()
    c.stage2.search = "psychic"
    with pytest.raises(ValueError, match="search"):
        c.validate()
    with pytest.raises(ValueError):
        hc.StageConfig(3)


def test_registration_moves_the_template_onto_the_scan():
    tv, tf, sv, sf = sphere_pair()
    calls = []
    out = hc.register(tv, tf, sv, scan_faces=sf, config=small_config(),
                      progress=lambda stage, it, losses: calls.append((stage, it, losses)))
    assert out["vertices"].shape == tv.shape
    np.testing.assert_allclose(out["vertices"], tv + out["offsets"], atol=1e-6)
    before = surface_error(tv, sv, sf)
    assert surface_error(out["vertices"], sv, sf) < 0.6 * before
    # Scan points to the registered surface: closer too (the distance both ways).
    assert surface_error(sv, out["vertices"], tf) < 0.6 * surface_error(sv, tv, tf)
    assert len(calls) == 160 and calls[0][0] == 1 and calls[-1][0] == 2
    assert set(calls[0][2]) == {"total", "data", "edge", "laplacian"}
    losses = out["stage1_losses"]
    assert losses.shape == (100, 4) and losses[-1, 0] < losses[0, 0]
    assert out["stage2_losses"].shape == (60, 4)


def test_registration_masks_and_point_input():
    tv, tf, sv, sf = sphere_pair()
    frozen = tv[:, 2] > 0.05
    normals = sv / np.linalg.norm(sv, axis=1, keepdims=True)
    config = small_config(15)
    config.stages = "stage1-only"
    out = hc.register(tv, tf, sv, scan_normals=normals, config=config,
                      stage1_free=~frozen)
    assert np.all(out["offsets"][frozen] == 0) and np.abs(out["offsets"][~frozen]).max() > 0
    assert out["stage2_losses"] is None


def test_progress_exception_stops_the_fit():
    tv, tf, sv, sf = sphere_pair()

    def stop(stage, it, losses):
        if it == 3:
            raise KeyError("stop here")

    with pytest.raises(KeyError, match="stop here"):
        hc.register(tv, tf, sv, scan_faces=sf, config=small_config(), progress=stop)


def test_registration_bad_input():
    tv, tf, sv, sf = sphere_pair()
    with pytest.raises(ValueError, match="scan_normals"):
        hc.register(tv, tf, sv)
    with pytest.raises(ValueError, match="scan_normals"):
        hc.register(tv, tf, sv, scan_normals=sv[:5])
    with pytest.raises(ValueError, match="stage1_free"):
        hc.register(tv, tf, sv, scan_faces=sf, stage1_free=np.ones(3, bool))
    with pytest.raises(ValueError, match="template_faces"):
        hc.register(tv, tf + 1000, sv, scan_faces=sf)
