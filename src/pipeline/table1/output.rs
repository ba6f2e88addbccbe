//! The Table-1 run folder: claimed when new or empty, resumed only with the same options.
//!
//! `.headcraft-table1` records the options of the run that claimed the folder. A non-empty
//! folder without it is refused (it is not ours); with it, a run continues only under
//! `resume` and identical options, so a resumed table never mixes two protocols. Inside a
//! claimed folder the run replaces only its own stage folders.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;

use super::Table1Options;
use crate::pipeline::progress::ProgressSink;
use crate::pipeline::synth::{SynthOptions, write_dataset};

const MANIFEST: &str = ".headcraft-table1";

/// A claimed run folder.
pub struct Table1Output {
    root: PathBuf,
}

impl Table1Output {
    /// Claim `root` for `options` (see the module docs).
    pub fn claim(root: &Path, options: &Table1Options, resume: bool) -> anyhow::Result<Self> {
        let manifest = root.join(MANIFEST);
        let recorded = serde_json::to_value(options)?;
        if root.exists() {
            let mut entries =
                std::fs::read_dir(root).with_context(|| format!("reading {}", root.display()))?;
            if entries.next().is_some() {
                if !manifest.is_file() {
                    bail!(
                        "{} is not empty and holds no Table-1 run; pass a new --out",
                        root.display()
                    );
                }
                if !resume {
                    bail!(
                        "{} holds a Table-1 run; pass --resume to continue it, or a new --out",
                        root.display()
                    );
                }
                let text = std::fs::read_to_string(&manifest)
                    .with_context(|| format!("reading {}", manifest.display()))?;
                let previous: serde_json::Value = serde_json::from_str(&text)
                    .with_context(|| format!("{}: not a Table-1 manifest", manifest.display()))?;
                if previous != recorded {
                    bail!(
                        "{}: --resume needs the options of the run there (recorded in {})",
                        root.display(),
                        manifest.display()
                    );
                }
                return Ok(Table1Output {
                    root: root.to_path_buf(),
                });
            }
        }
        std::fs::create_dir_all(root).with_context(|| format!("creating {}", root.display()))?;
        hc_geom::io::write_atomic(
            &manifest,
            serde_json::to_string_pretty(&recorded)?.as_bytes(),
        )?;
        Ok(Table1Output {
            root: root.to_path_buf(),
        })
    }

    /// The dataset `name` (`synth.out` must be `root/name`): kept when a previous run
    /// finished it (its `dataset.json` exists; synthesis renames a finished dataset into
    /// place, so one that exists is whole), synthesised otherwise.
    pub fn dataset(
        &self,
        name: &str,
        synth: &SynthOptions,
        device: &Device,
        progress: &dyn ProgressSink,
    ) -> anyhow::Result<PathBuf> {
        let dir = self.root.join(name);
        debug_assert_eq!(synth.out, dir);
        if !dir.join("dataset.json").is_file() {
            write_dataset(synth, device, progress)
                .with_context(|| format!("synthesising {}", dir.display()))?;
        }
        Ok(dir)
    }

    /// The stage folder `name` (a relative path), new and empty: this run's previous one
    /// is replaced.
    pub fn fresh(&self, name: &str) -> anyhow::Result<PathBuf> {
        let dir = self.root.join(name);
        if dir.exists() {
            std::fs::remove_dir_all(&dir)
                .with_context(|| format!("replacing {}", dir.display()))?;
        }
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_an_own_folder_with_the_same_options_is_resumed() {
        let tmp = tempfile::tempdir().unwrap();
        let options = Table1Options::tiny();
        // Someone else's folder is refused, with or without --resume.
        let theirs = tmp.path().join("theirs");
        std::fs::create_dir_all(&theirs).unwrap();
        std::fs::write(theirs.join("notes.txt"), "mine").unwrap();
        for resume in [false, true] {
            let e = Table1Output::claim(&theirs, &options, resume)
                .err()
                .unwrap();
            assert!(e.to_string().contains("holds no Table-1 run"), "{e}");
        }
        assert_eq!(
            std::fs::read_to_string(theirs.join("notes.txt")).unwrap(),
            "mine"
        );

        // Ours: claimed when new, refused without --resume, refused with other options.
        let ours = tmp.path().join("ours");
        let claimed = Table1Output::claim(&ours, &options, false).unwrap();
        std::fs::write(claimed.fresh("heads").unwrap().join("a"), "x").unwrap();
        assert!(Table1Output::claim(&ours, &options, false).is_err());
        let other = Table1Options {
            samples: options.samples + 1,
            ..options.clone()
        };
        let e = Table1Output::claim(&ours, &other, true).err().unwrap();
        assert!(e.to_string().contains("--resume needs the options"), "{e}");
        let resumed = Table1Output::claim(&ours, &options, true).unwrap();
        assert!(!resumed.fresh("heads").unwrap().join("a").exists());
    }
}
