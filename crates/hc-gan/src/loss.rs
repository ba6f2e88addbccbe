//! Adversarial losses (Goodfellow et al. 2014, non-saturating form; Karras et al. 2020, App. B).

use burn::tensor::Tensor;
use burn::tensor::activation::softplus;

/// Generator loss `mean softplus(−D(G(z)))`. `fake_logits`: `[N, 1]` → `[1]`.
pub fn generator_loss(fake_logits: Tensor<2>) -> Tensor<1> {
    softplus(fake_logits.neg(), 1.0).mean()
}

/// Discriminator loss `mean softplus(D(G(z))) + mean softplus(−D(x))`.
/// `fake_logits`, `real_logits`: `[N, 1]` → `[1]`.
pub fn discriminator_loss(fake_logits: Tensor<2>, real_logits: Tensor<2>) -> Tensor<1> {
    softplus(fake_logits, 1.0).mean() + softplus(real_logits.neg(), 1.0).mean()
}
