//! Makes the trained-generator fixture of `tests/inversion.rs`
//! (`crates/hc-invert/tests/data/blobs16`): hc-gan's `train_on` for
//! `tests/common/fixture.rs::STEPS` steps on 256 smooth random blobs (16², 3 channels),
//! then keeps only what `checkpoint::load_generator` reads (config, normalisation,
//! `latest.json`, `g_ema.bpk`) and prints the weights' hash and the MMD² check.
//! `train_fixture --hash RUN_DIR` prints the weights' hash of an existing folder.
//!
//! Reproduce (from the workspace root, same feature set as the tests):
//!
//! ```text
//! cargo build --workspace --examples
//! $CARGO_TARGET_DIR/debug/examples/train_fixture crates/hc-invert/tests/data/blobs16
//! ```
//!
//! then put the printed hash into `tests/common/fixture.rs::G_EMA_FNV1A`. Training is
//! deterministic: a second run gave the same weights hash.

#[path = "../tests/common/fixture.rs"]
mod fixture;

use std::path::PathBuf;

use burn::module::Module;
use burn::tensor::Device;
use hc_gan::Generator;
use hc_gan::checkpoint;
use hc_gan::dataset::MapDataset;
use hc_gan::metrics::{RandomFeatures, map_median_bandwidth, map_mmd2};
use hc_gan::rng::to_f64_vec;
use hc_gan::train::{Progress, Trainer, sample, train_on};

fn maps_of(g: &Generator, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let t = sample(g, n, 1.0, seed, &Device::flex());
    let per = t.dims()[1..].iter().product();
    to_f64_vec(t)
        .expect("readback")
        .chunks(per)
        .map(|c| c.to_vec())
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() == 2 && args[0] == "--hash" {
        // The weights hash of an existing run folder.
        let (g, _) = checkpoint::load_generator(std::path::Path::new(&args[1]), &Device::flex())?;
        println!("{:#018x}", fixture::weights_hash(&g));
        return Ok(());
    }
    let out = args
        .first()
        .map(PathBuf::from)
        .ok_or("usage: train_fixture OUT_DIR | train_fixture --hash RUN_DIR")?;
    if out.exists() {
        std::fs::remove_dir_all(&out)?;
    }
    let device = Device::flex().autodiff();
    let data = MapDataset::from_raw(fixture::training_maps(), fixture::CHANNELS, fixture::RES)?;
    let config = fixture::train_config();
    let untrained = Trainer::new(config.clone(), &device)?.g_ema.valid();
    let clock = std::time::Instant::now();
    let t = train_on(config, &data, &out, false, &device, &mut |p: &Progress| {
        if p.stats.step.is_multiple_of(100) {
            eprintln!("{:?}", p.stats);
        }
    })?;
    let secs = clock.elapsed().as_secs_f64();
    // Keep only the EMA generator of the last checkpoint.
    let l = checkpoint::latest(&out)?.ok_or("no checkpoint written")?;
    let dir = out.join(&l.dir);
    for e in std::fs::read_dir(&dir)? {
        let p = e?.path();
        if p.file_name().and_then(|n| n.to_str()) != Some("g_ema.bpk") {
            std::fs::remove_file(&p)?;
        }
    }
    let hash = fixture::weights_hash(&checkpoint::load_generator(&out, &Device::flex())?.0);

    // The learning check the test repeats: MMD² to held-out blobs.
    let nz = &data.normalization;
    let hw = fixture::RES * fixture::RES;
    let held_out: Vec<Vec<f64>> = fixture::blobs(256, 2)
        .into_iter()
        .map(|m| {
            m.iter()
                .enumerate()
                .map(|(i, v)| (v - nz.mean()[i / hw]) / nz.std()[i / hw])
                .collect()
        })
        .collect();
    let feats = RandomFeatures::new(fixture::CHANNELS * hw, 64, 99);
    let bw = map_median_bandwidth(&feats, &held_out);
    let trained = map_mmd2(&feats, &maps_of(&t.g_ema.valid(), 256, 11), &held_out, bw);
    let before = map_mmd2(&feats, &maps_of(&untrained, 256, 11), &held_out, bw);
    println!(
        "trained {} steps in {secs:.0} s; MMD² trained {trained:.4e}, untrained {before:.4e}; \
         weights hash {hash:#018x}",
        t.step
    );
    Ok(())
}
