//! A run's `normalization.json` through `Normalization::load` (and `load_for`, as
//! `invert` and `sample` call it for a 6-channel generator).
#![no_main]

use hc_gan::dataset::Normalization;
use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = write_input("normalization.json", data);
    match Normalization::load(&path) {
        Ok(n) => {
            // What loads is validated: finite means, finite positive stds, one per channel.
            assert_eq!(n.mean().len(), n.std().len());
            assert!(n.mean().iter().all(|m| m.is_finite()));
            assert!(n.std().iter().all(|s| s.is_finite() && *s > 0.0));
        }
        Err(e) => assert_names_file(&e, &path),
    }
    if let Err(e) = Normalization::load_for(&path, 6) {
        assert_names_file(&e, &path);
    }
});
