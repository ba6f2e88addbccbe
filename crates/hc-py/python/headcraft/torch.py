"""PyTorch glue: the Chamfer distance as a ``torch.autograd.Function`` whose backward is
the gradient computed in Rust (``headcraft.chamfer``: nearest neighbours on a k-d tree,
the burn graph for the distances and their gradients).

    from headcraft.torch import chamfer
    loss = chamfer(x, y)          # x (N, 3), y (M, 3) floating-point tensors
    loss.backward()               # x.grad and y.grad, as for any torch op

What it supports:

- ``x`` and ``y`` of any floating dtype and any strides (transposed or sliced views are
  read as they are). float32 and float64 are computed in that precision (float64 when
  either is float64); float16 and bfloat16 are computed in float32. The value has the
  promoted dtype of ``x`` and ``y``, each gradient its input's dtype.
- Any device, both inputs on the same one: the computation runs on the CPU, inputs on
  another device are copied to it and the value and gradients copied back.
- Gradients with respect to ``x``, ``y`` or both (only those that require grad are
  returned); the incoming gradient scales them, so ``w * chamfer(x, y)`` and sums with
  other losses backpropagate as usual.
- The keyword options of ``headcraft.chamfer``: ``direction``, ``squared``, ``reduction``
  (``"mean"`` over the kept points of each direction, or ``"sum"``), ``max_dist2``,
  ``max_normal_deviation``, ``x_normals``, ``y_normals``, ``x_mask``, ``y_mask``,
  ``x_weights``, ``y_weights``. Tensor options may live on any device. Normals and masks
  enter only through hard decisions (pruning, exclusion), whose derivative is zero almost
  everywhere, so normals that require grad are accepted and get no gradient. Weights
  enter the value smoothly: a weight tensor that requires grad raises ``ValueError``
  (pass ``weights.detach()`` to use it as a constant).

What it does not support: derivatives of the gradient (double backward:
``create_graph=True`` followed by a backward through the gradient, as gradient
penalties, Hessian-vector products or ``torch.autograd.gradgradcheck`` need). The
gradient comes from Rust as numbers without a graph, so such a backward raises
``RuntimeError`` rather than silently returning a zero second derivative. A plain
``create_graph=True`` backward of a larger loss still works as long as nothing
differentiates this term's gradient again. Batched ``(B, N, 3)`` inputs are not
supported (call it once per cloud).
"""

import numpy as np
import torch

from . import _native

__all__ = ["ChamferFunction", "chamfer"]

#: Dtypes the Rust side computes in; other floating dtypes are computed in float32.
_NATIVE_DTYPES = (torch.float32, torch.float64)

_DOUBLE_BACKWARD = (
    "headcraft.torch.chamfer is differentiable once: its gradient is computed in Rust "
    "without a graph, so it cannot be differentiated again (double backward, e.g. a "
    "gradient penalty or gradgradcheck, is not supported)"
)


def _check_points(name, t):
    if not isinstance(t, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(t).__name__}")
    if not t.is_floating_point():
        raise TypeError(f"{name} must be a floating-point tensor, got {t.dtype}")
    if t.dim() != 2 or t.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {tuple(t.shape)}")


def _to_numpy(value):
    """A tensor as a CPU numpy array (strided views stay views); anything else as is."""
    if not isinstance(value, torch.Tensor):
        return value
    t = value.detach().cpu()
    if t.is_floating_point() and t.dtype not in _NATIVE_DTYPES:
        t = t.to(torch.float32)
    return t.resolve_conj().resolve_neg().numpy()


def _check_weights(options):
    for name in ("x_weights", "y_weights"):
        w = options.get(name)
        if isinstance(w, torch.Tensor) and w.requires_grad and torch.is_grad_enabled():
            raise ValueError(
                f"{name} requires grad, but headcraft.torch.chamfer has no gradient with "
                f"respect to the weights: pass {name}.detach() to use them as constants"
            )


class _FirstOrderOnly(torch.autograd.Function):
    """Identity on an already computed gradient whose own backward raises: attached when
    the backward runs with ``create_graph=True``, so that differentiating the gradient
    again fails loudly instead of treating the Rust gradient as a constant."""

    @staticmethod
    def forward(ctx, grad, *inputs):
        return grad.clone()

    @staticmethod
    def backward(ctx, *grad_outputs):
        raise RuntimeError(_DOUBLE_BACKWARD)


class ChamferFunction(torch.autograd.Function):
    """``(x, y, options) -> value``; backward multiplies the saved Rust gradients by the
    incoming gradient (the value is a scalar, so the Jacobian is the gradient itself)."""

    @staticmethod
    def forward(ctx, x, y, options):
        _check_points("x", x)
        _check_points("y", y)
        if x.device != y.device:
            raise ValueError(f"x and y must be on the same device, got {x.device} and {y.device}")
        kwargs = {k: _to_numpy(v) for k, v in options.items()}
        value, grad_x, grad_y = _native.chamfer(_to_numpy(x), _to_numpy(y), **kwargs)
        ctx.grad_x = torch.from_numpy(np.asarray(grad_x)).to(device=x.device, dtype=x.dtype)
        ctx.grad_y = torch.from_numpy(np.asarray(grad_y)).to(device=y.device, dtype=y.dtype)
        ctx.save_for_backward(x, y)
        dtype = torch.promote_types(x.dtype, y.dtype)
        return torch.tensor(value, dtype=dtype, device=x.device)

    @staticmethod
    def backward(ctx, grad_output):
        inputs = ctx.saved_tensors
        second_order = torch.is_grad_enabled() and (
            grad_output.requires_grad or any(t.requires_grad for t in inputs)
        )

        def scaled(grad):
            g = grad_output.to(grad.dtype) * grad
            return _FirstOrderOnly.apply(g, *inputs) if second_order else g

        gx = scaled(ctx.grad_x) if ctx.needs_input_grad[0] else None
        gy = scaled(ctx.grad_y) if ctx.needs_input_grad[1] else None
        return gx, gy, None


def chamfer(x, y, **options):
    """Chamfer distance between ``x`` ``(N, 3)`` and ``y`` ``(M, 3)`` as a differentiable
    0-d tensor (see ``headcraft.chamfer`` for the options and the module doc for what
    the wrapper supports)."""
    # Here, not in forward: autograd runs forward with grad mode off.
    _check_weights(options)
    return ChamferFunction.apply(x, y, options)
