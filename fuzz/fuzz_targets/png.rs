//! PNG (any colour type; 8- and 16-bit) through `hc_geom::io::read_png`.
#![no_main]

use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = write_input("input.png", data);
    match hc_geom::io::read_png(&path) {
        Ok(image) => {
            // What the reader returns is validated: one sample per pixel and channel.
            let n = image.width as usize * image.height as usize * image.channels as usize;
            assert_eq!(image.data.len(), n);
        }
        Err(e) => assert_names_file(&e, &path),
    }
});
