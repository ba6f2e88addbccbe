//! Differentiable geometric operators on burn tensors (normals, Laplacians, smoothing).
