"""headcraft.torch.chamfer against a brute-force Chamfer written in plain torch (values and
gradients of every option), torch.autograd.gradcheck in float64, and the wrapper's
dtype, stride, device, incoming-gradient and double-backward behaviour."""

import numpy as np
import pytest

torch = pytest.importorskip(
    "torch",
    reason="torch is not installed, so the headcraft.torch tests are skipped; to run them, "
    "pip install torch into this venv (the CPU-only build is enough) and run "
    "python -m pytest crates/hc-py/tests/test_torch.py (docs/python.md, PyTorch)",
)

import headcraft as hc  # noqa: E402
from headcraft.torch import chamfer  # noqa: E402


def brute_chamfer(x, y, *, direction="both", squared=True, reduction="mean", max_dist2=None,
                  max_normal_deviation=None, x_normals=None, y_normals=None, x_mask=None,
                  y_mask=None, x_weights=None, y_weights=None, eps=1e-12):
    """The Chamfer distance by an all-pairs search in torch, autograd through the gathered
    nearest neighbours (the neighbour choice and the pruning are hard decisions)."""

    def side(p, q, p_normals, q_normals, mask, weights):
        nn = torch.cdist(p.detach(), q.detach()).argmin(1)
        d2 = ((p - q[nn]) ** 2).sum(1)
        d = d2 if squared else (d2 + eps * eps).sqrt() - eps
        w = torch.ones_like(d2) if weights is None else torch.as_tensor(weights).to(d2)
        if mask is not None:
            w = w * torch.as_tensor(mask).to(d2)
        if max_dist2 is not None:
            w = w * (d2.detach() < max_dist2).to(d2)
        if max_normal_deviation is not None:
            a, b = torch.as_tensor(p_normals).to(d2), torch.as_tensor(q_normals).to(d2)[nn]
            cos = (a * b).sum(1) / (a.norm(dim=1) * b.norm(dim=1))
            w = w * ((1 - cos.abs()) < max_normal_deviation).to(d2)
        total = (w * d).sum()
        return total if reduction == "sum" else total / w.sum().clamp_min(1e-30)

    value = 0
    if direction in ("both", "x_to_y"):
        value = value + side(x, y, x_normals, y_normals, x_mask, x_weights)
    if direction in ("both", "y_to_x"):
        value = value + side(y, x, y_normals, x_normals, y_mask, y_weights)
    return value


def clouds(n=40, m=30, dtype=torch.float64, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 3, dtype=dtype, generator=g)
    y = torch.rand(m, 3, dtype=dtype, generator=g)
    return x, y


def per_point_options(n, m, seed=1):
    """Masks, weights and normals for clouds of n and m points (numpy, as a user has them)."""
    rng = np.random.default_rng(seed)
    return {
        "x_mask": rng.random(n) < 0.7,
        "y_mask": rng.random(m) < 0.7,
        "x_weights": rng.uniform(0.5, 2.0, n),
        "y_weights": rng.uniform(0.5, 2.0, m),
        "x_normals": rng.normal(size=(n, 3)),
        "y_normals": rng.normal(size=(m, 3)),
    }


OPTION_SETS = {
    "default": {},
    "sum": {"reduction": "sum"},
    "x_to_y": {"direction": "x_to_y"},
    "y_to_x_sum": {"direction": "y_to_x", "reduction": "sum"},
    "not_squared": {"squared": False},
    "pruned": {"max_dist2": 0.01},
    "masks": {"x_mask": ..., "y_mask": ...},
    "weights": {"x_weights": ..., "y_weights": ...},
    "normal_pruning": {"x_normals": ..., "y_normals": ..., "max_normal_deviation": 0.5},
    "everything": {"x_mask": ..., "y_weights": ..., "x_normals": ..., "y_normals": ...,
                   "max_normal_deviation": 0.7, "max_dist2": 0.02, "squared": False},
}


def options(name, n, m):
    """The option set `name`, its `...` placeholders filled for clouds of n and m points."""
    extra = per_point_options(n, m)
    return {k: extra[k] if v is ... else v for k, v in OPTION_SETS[name].items()}


def value_and_grads(f, x, y, **kw):
    x = x.detach().clone().requires_grad_()
    y = y.detach().clone().requires_grad_()
    value = f(x, y, **kw)
    value.backward()
    return value.detach(), x.grad, y.grad


@pytest.mark.parametrize("name", sorted(OPTION_SETS))
def test_value_and_both_gradients_match_brute_force(name):
    x, y = clouds()
    kw = options(name, len(x), len(y))
    v, gx, gy = value_and_grads(chamfer, x, y, **kw)
    rv, rgx, rgy = value_and_grads(brute_chamfer, x, y, **kw)
    assert v.dtype == torch.float64 and v.shape == ()
    assert rv.item() > 0, "the option set leaves nothing to compare"
    torch.testing.assert_close(v, rv, rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(gx, rgx, rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(gy, rgy, rtol=1e-9, atol=1e-12)
    # Each direction moves both clouds (sources and their nearest targets).
    assert gx.abs().sum() > 0 and gy.abs().sum() > 0


def test_float32_matches_brute_force():
    x, y = clouds(200, 150, dtype=torch.float32)
    v, gx, gy = value_and_grads(chamfer, x, y)
    rv, rgx, rgy = value_and_grads(brute_chamfer, x, y)
    assert v.dtype == gx.dtype == gy.dtype == torch.float32
    torch.testing.assert_close(v, rv, rtol=1e-5, atol=1e-7)
    torch.testing.assert_close(gx, rgx, rtol=1e-4, atol=1e-7)
    torch.testing.assert_close(gy, rgy, rtol=1e-4, atol=1e-7)


@pytest.mark.parametrize("name", ["default", "sum", "x_to_y", "not_squared", "everything",
                                  "weights"])
def test_gradcheck_float64(name):
    x, y = clouds(30, 25)
    kw = options(name, len(x), len(y))
    x.requires_grad_()
    y.requires_grad_()
    assert torch.autograd.gradcheck(lambda a, b: chamfer(a, b, **kw), (x, y), eps=1e-6,
                                    atol=1e-6, rtol=1e-4)


def test_gradient_with_respect_to_one_input_only():
    x, y = clouds()
    _, rgx, rgy = value_and_grads(brute_chamfer, x, y)
    yg = y.clone().requires_grad_()
    chamfer(x, yg).backward()
    torch.testing.assert_close(yg.grad, rgy)
    xg = x.clone().requires_grad_()
    chamfer(xg, y).backward()
    torch.testing.assert_close(xg.grad, rgx)
    # Nothing requires grad: a plain value, no graph.
    v = chamfer(x, y)
    assert v.grad_fn is None and not v.requires_grad
    torch.testing.assert_close(v, brute_chamfer(x, y))


def test_incoming_gradient_scales_and_sums_with_other_terms():
    x, y = clouds()
    _, gx, gy = value_and_grads(chamfer, x, y)
    xg, yg = x.clone().requires_grad_(), y.clone().requires_grad_()
    loss = 3.5 * chamfer(xg, yg) + (xg**2).sum()
    loss.backward()
    torch.testing.assert_close(xg.grad, 3.5 * gx + 2 * x)
    torch.testing.assert_close(yg.grad, 3.5 * gy)


def test_strided_inputs_give_the_contiguous_result():
    x, y = clouds(40, 30)
    # x as the transpose of a (3, N) tensor, y as every other row of a larger tensor.
    xt = x.t().contiguous().t().requires_grad_()
    big = torch.zeros(60, 3, dtype=y.dtype)
    big[::2] = y
    big.requires_grad_()
    ys = big[::2]
    assert not xt.is_contiguous() and not ys.is_contiguous()
    chamfer(xt, ys).backward()
    _, gx, gy = value_and_grads(chamfer, x, y)
    torch.testing.assert_close(xt.grad, gx)
    torch.testing.assert_close(big.grad[::2], gy)
    assert big.grad[1::2].abs().sum() == 0


def test_mixed_precision_promotes_the_value_and_keeps_each_gradient_dtype():
    x, y = clouds()
    x32 = x.float().requires_grad_()
    y64 = y.clone().requires_grad_()
    v = chamfer(x32, y64)
    v.backward()
    assert v.dtype == torch.float64
    assert x32.grad.dtype == torch.float32 and y64.grad.dtype == torch.float64
    # Computed in float64 on the float32 values of x.
    rv, rgx, rgy = value_and_grads(brute_chamfer, x.float().double(), y)
    torch.testing.assert_close(v.detach(), rv, rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(x32.grad, rgx.float())
    torch.testing.assert_close(y64.grad, rgy, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16])
def test_half_precision_runs_in_float32(dtype):
    x, y = clouds(dtype=dtype)
    xh, yh = x.clone().requires_grad_(), y.clone().requires_grad_()
    v = chamfer(xh, yh)
    v.backward()
    assert v.dtype == xh.grad.dtype == yh.grad.dtype == dtype
    rv, rgx, rgy = value_and_grads(chamfer, x.float(), y.float())
    torch.testing.assert_close(v.float(), rv.to(dtype).float())
    torch.testing.assert_close(xh.grad.float(), rgx.to(dtype).float())
    torch.testing.assert_close(yh.grad.float(), rgy.to(dtype).float())


def test_tensor_options_match_numpy_options():
    x, y = clouds()
    kw = options("everything", len(x), len(y))
    as_tensors = {k: torch.as_tensor(v) if isinstance(v, np.ndarray) else v
                  for k, v in kw.items()}
    a = value_and_grads(chamfer, x, y, **kw)
    b = value_and_grads(chamfer, x, y, **as_tensors)
    for p, q in zip(a, b):
        torch.testing.assert_close(p, q, rtol=0, atol=0)


def test_matches_numpy_api():
    x, y = clouds(dtype=torch.float32)
    v, gx, gy = value_and_grads(chamfer, x, y, reduction="sum")
    nv, ngx, ngy = hc.chamfer(x.numpy(), y.numpy(), reduction="sum")
    assert v.item() == pytest.approx(nv, rel=1e-6)
    np.testing.assert_allclose(gx.numpy(), ngx, rtol=1e-6)
    np.testing.assert_allclose(gy.numpy(), ngy, rtol=1e-6)


def test_normals_that_require_grad_are_constants():
    x, y = clouds()
    kw = options("normal_pruning", len(x), len(y))
    xn = torch.as_tensor(kw["x_normals"]).requires_grad_()
    xg = x.clone().requires_grad_()
    v = chamfer(xg, y, **{**kw, "x_normals": xn})
    v.backward()
    assert xn.grad is None
    torch.testing.assert_close(v.detach(), brute_chamfer(x, y, **kw))


def test_weights_that_require_grad_are_refused():
    x, y = clouds()
    w = torch.ones(len(x), dtype=x.dtype, requires_grad=True)
    with pytest.raises(ValueError, match=r"x_weights requires grad.*x_weights\.detach\(\)"):
        chamfer(x.requires_grad_(), y, x_weights=w)
    with torch.no_grad():
        v = chamfer(x, y, x_weights=w)
    torch.testing.assert_close(v, brute_chamfer(x, y))


def test_create_graph_gives_the_first_derivative_and_refuses_the_second():
    x, y = clouds()
    _, gx, _ = value_and_grads(chamfer, x, y)
    xg = x.clone().requires_grad_()
    (g,) = torch.autograd.grad(chamfer(xg, y), xg, create_graph=True)
    torch.testing.assert_close(g.detach(), gx)
    assert g.requires_grad
    with pytest.raises(RuntimeError, match="differentiable once"):
        g.square().sum().backward()
    # A scale that requires grad gives the gradient a graph; the part through x and y
    # would be missing from it, so this too must raise instead of returning a wrong
    # (zero) second derivative with respect to x.
    w = torch.tensor(2.0, dtype=x.dtype, requires_grad=True)
    (g,) = torch.autograd.grad(w * chamfer(xg, y), xg, create_graph=True)
    torch.testing.assert_close(g.detach(), 2 * gx)
    with pytest.raises(RuntimeError, match="differentiable once"):
        g.square().sum().backward()
    yg = y.clone().requires_grad_()
    with pytest.raises(RuntimeError, match="differentiable once"):
        torch.autograd.gradgradcheck(lambda a, b: chamfer(a, b), (xg, yg))


def test_bad_inputs_raise_named_errors():
    x, y = clouds()
    with pytest.raises(ValueError, match=r"x must have shape \(N, 3\), got \(4, 2\)"):
        chamfer(torch.zeros(4, 2), y)
    with pytest.raises(ValueError, match=r"y must have shape \(N, 3\), got \(2, 5, 3\)"):
        chamfer(x, torch.zeros(2, 5, 3))
    with pytest.raises(TypeError, match="y must be a floating-point tensor, got torch.int64"):
        chamfer(x, torch.zeros(5, 3, dtype=torch.int64))
    with pytest.raises(TypeError, match="x must be a torch.Tensor, got ndarray"):
        chamfer(x.numpy(), y)
    with pytest.raises(ValueError, match="same device, got cpu and meta"):
        chamfer(x, torch.empty(5, 3, device="meta"))
    with pytest.raises(ValueError, match=r"x_mask must have shape \(40,\)"):
        chamfer(x, y, x_mask=torch.ones(39, dtype=torch.bool))
    with pytest.raises(ValueError, match="reduction"):
        chamfer(x, y, reduction="max")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_inputs_come_back_on_their_device():
    x, y = clouds()
    xc, yc = x.cuda().requires_grad_(), y.cuda().requires_grad_()
    v = chamfer(xc, yc)
    v.backward()
    assert v.device == xc.grad.device == yc.grad.device == xc.device
    _, gx, gy = value_and_grads(chamfer, x, y)
    torch.testing.assert_close(xc.grad.cpu(), gx)
    torch.testing.assert_close(yc.grad.cpu(), gy)
