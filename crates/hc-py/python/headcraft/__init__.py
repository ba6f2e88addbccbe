"""headcraft: the HeadCraft geometry kernels (meshes, subdivision, spatial queries, losses
with gradients, UV maps, two-stage registration, distribution metrics) for numpy.

Arrays go in as float32 or float64 of any strides and come out in the inputs' precision;
meshes are ``(V, F)`` pairs of ``(N, 3)`` positions and ``(F, 3)`` int faces. Shape errors
raise ``ValueError`` naming the argument, file errors ``OSError``. ``headcraft.torch``
wraps the Chamfer distance as a ``torch.autograd.Function``. See docs/python.md.
"""

from ._native import (
    MeshIndex,
    PointIndex,
    RegistrationConfig,
    StageConfig,
    chamfer,
    chamfer_matrix,
    closest_points,
    distribution_metrics,
    edge_loss,
    hemisphere_uvs,
    icosphere,
    laplacian_loss,
    nearest_neighbors,
    point_to_surface,
    read_mesh,
    register,
    sample_surface,
    subdivide_adaptive,
    subdivide_uniform,
    surface_to_points,
    uv_bake,
    uv_sample,
    uv_sample_vertices,
    write_mesh,
)

__all__ = [
    "MeshIndex",
    "PointIndex",
    "RegistrationConfig",
    "StageConfig",
    "chamfer",
    "chamfer_matrix",
    "closest_points",
    "distribution_metrics",
    "edge_loss",
    "hemisphere_uvs",
    "icosphere",
    "laplacian_loss",
    "nearest_neighbors",
    "operator_matrix",
    "point_to_surface",
    "read_mesh",
    "register",
    "sample_surface",
    "subdivide_adaptive",
    "subdivide_uniform",
    "surface_to_points",
    "uv_bake",
    "uv_sample",
    "uv_sample_vertices",
    "write_mesh",
]


def operator_matrix(operator):
    """The subdivision operator ``((data, (rows, cols)), shape)`` that ``subdivide_*``
    return as a ``scipy.sparse.csr_array`` (needs SciPy): ``fine = S @ coarse``."""
    import scipy.sparse

    (data, (rows, cols)), shape = operator
    return scipy.sparse.coo_array((data, (rows, cols)), shape=shape).tocsr()
