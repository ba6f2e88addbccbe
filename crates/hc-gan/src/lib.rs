//! StyleGAN2 for UV maps.
