//! Spatial queries: nearest points, closest points on meshes, ray casting.
