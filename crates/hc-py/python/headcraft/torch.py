"""PyTorch glue: the Chamfer distance as a ``torch.autograd.Function`` whose backward is
the gradient computed in Rust (``headcraft.chamfer``: nearest neighbours on a k-d tree,
the burn graph for the distances and their gradients).

    from headcraft.torch import chamfer
    loss = chamfer(x, y)          # x (N, 3), y (M, 3) tensors, any device, float32/64
    loss.backward()

The computation runs on the CPU: inputs on another device are copied to it and the
result and gradients copied back. Keyword options are those of ``headcraft.chamfer``
(direction, squared, reduction, max_dist2, max_normal_deviation, x_normals, y_normals,
x_mask, y_mask, x_weights, y_weights); tensor-valued options are taken as constants.
"""

import numpy as np
import torch

from . import _native

__all__ = ["ChamferFunction", "chamfer"]


def _to_numpy(value):
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().numpy()
    return value


class ChamferFunction(torch.autograd.Function):
    """``(x, y, options) -> value``; backward multiplies the saved Rust gradients by the
    incoming gradient (the value is a scalar, so the Jacobian is the gradient itself)."""

    @staticmethod
    def forward(ctx, x, y, options):
        for name, t in (("x", x), ("y", y)):
            if t.dim() != 2 or t.shape[1] != 3:
                raise ValueError(f"{name} must have shape (N, 3), got {tuple(t.shape)}")
        kwargs = {k: _to_numpy(v) for k, v in options.items()}
        value, grad_x, grad_y = _native.chamfer(_to_numpy(x), _to_numpy(y), **kwargs)
        dtype = torch.promote_types(x.dtype, y.dtype)
        ctx.save_for_backward(
            torch.from_numpy(np.ascontiguousarray(grad_x)).to(device=x.device, dtype=x.dtype),
            torch.from_numpy(np.ascontiguousarray(grad_y)).to(device=y.device, dtype=y.dtype),
        )
        return torch.tensor(value, dtype=dtype, device=x.device)

    @staticmethod
    def backward(ctx, grad_output):
        grad_x, grad_y = ctx.saved_tensors
        gx = grad_output.to(grad_x.dtype) * grad_x if ctx.needs_input_grad[0] else None
        gy = grad_output.to(grad_y.dtype) * grad_y if ctx.needs_input_grad[1] else None
        return gx, gy, None


def chamfer(x, y, **options):
    """Chamfer distance between ``x`` ``(N, 3)`` and ``y`` ``(M, 3)`` as a differentiable
    0-d tensor (see ``headcraft.chamfer`` for the options)."""
    return ChamferFunction.apply(x, y, options)
