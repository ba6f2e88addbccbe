"""Shared fixtures: small seeded inputs and numpy references."""

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def brute_nearest(points, queries):
    """Index and squared distance of the nearest point of every query (brute force)."""
    d2 = ((queries[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    idx = d2.argmin(1)
    return idx, d2[np.arange(len(queries)), idx]
