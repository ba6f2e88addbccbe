"""The torch.autograd.Function around the Rust Chamfer gradients (skipped without torch)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torch is not installed: the torch glue is untested")

import headcraft as hc  # noqa: E402
from headcraft.torch import chamfer  # noqa: E402


def test_gradcheck_float64():
    g = torch.Generator().manual_seed(0)
    x = torch.rand(30, 3, dtype=torch.float64, generator=g, requires_grad=True)
    y = torch.rand(25, 3, dtype=torch.float64, generator=g, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: chamfer(a, b), (x, y), eps=1e-6, atol=1e-6)
    assert torch.autograd.gradcheck(
        lambda a, b: chamfer(a, b, max_dist2=0.05, squared=False), (x, y), eps=1e-6, atol=1e-6)


def test_matches_numpy_api():
    x = torch.rand(50, 3, dtype=torch.float32, requires_grad=True)
    y = torch.rand(40, 3, dtype=torch.float32)
    loss = chamfer(x, y, reduction="sum")
    loss.backward()
    v, gx, _ = hc.chamfer(x.detach().numpy(), y.numpy(), reduction="sum")
    assert loss.item() == pytest.approx(v, rel=1e-6)
    np.testing.assert_allclose(x.grad.numpy(), gx, rtol=1e-6)
    assert y.grad is None


def test_shape_error():
    with pytest.raises(ValueError, match="x"):
        chamfer(torch.zeros(4, 2), torch.zeros(4, 3))
