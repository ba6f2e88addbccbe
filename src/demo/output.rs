//! The demo's output folder: it writes only into folders it created, and replaces a
//! previous demo's outputs only when asked.
//!
//! A new or empty `--out` is claimed by writing `.headcraft-demo` (the names of the
//! stage folders the demo made there). A non-empty `--out` is refused unless it holds
//! that manifest and `--overwrite` is given; even then only the folders the manifest
//! lists are replaced, so a user's own `data/` beside a demo is never touched.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

const MANIFEST: &str = ".headcraft-demo";

/// A claimed output folder.
pub struct DemoOutput {
    root: PathBuf,
    /// Stage folders this demo (or the previous one, when overwriting) created.
    owned: BTreeSet<String>,
}

impl DemoOutput {
    /// Claim `root` (see the module docs).
    pub fn claim(root: &Path, overwrite: bool) -> anyhow::Result<Self> {
        let manifest = root.join(MANIFEST);
        let owned = if root.exists() {
            let mut entries =
                std::fs::read_dir(root).with_context(|| format!("reading {}", root.display()))?;
            if entries.next().is_none() {
                BTreeSet::new()
            } else if !manifest.is_file() {
                bail!(
                    "{} is not empty and was not written by the demo; pass a new --out",
                    root.display()
                );
            } else if !overwrite {
                bail!(
                    "{} holds a previous demo; pass --overwrite to replace its folders, or a \
                     new --out",
                    root.display()
                );
            } else {
                let text = std::fs::read_to_string(&manifest)
                    .with_context(|| format!("reading {}", manifest.display()))?;
                serde_json::from_str(&text)
                    .with_context(|| format!("{}: not a demo manifest", manifest.display()))?
            }
        } else {
            std::fs::create_dir_all(root)
                .with_context(|| format!("creating {}", root.display()))?;
            BTreeSet::new()
        };
        let out = DemoOutput {
            root: root.to_path_buf(),
            owned,
        };
        out.save()?;
        Ok(out)
    }

    fn save(&self) -> anyhow::Result<()> {
        hc_geom::io::write_atomic(
            self.root.join(MANIFEST),
            serde_json::to_string(&self.owned)?.as_bytes(),
        )?;
        Ok(())
    }

    /// The stage folder `name`, new and empty: a previous demo's is replaced; anything
    /// else of that name is an error.
    pub fn stage(&mut self, name: &str) -> anyhow::Result<PathBuf> {
        let dir = self.root.join(name);
        if dir.exists() {
            if !self.owned.contains(name) {
                bail!(
                    "{} exists and was not written by the demo; it is left alone",
                    dir.display()
                );
            }
            std::fs::remove_dir_all(&dir)
                .with_context(|| format!("replacing the demo's {}", dir.display()))?;
        }
        self.owned.insert(name.to_string());
        self.save()?;
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant(path: &Path, text: &str) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }

    #[test]
    fn user_files_in_the_output_folder_are_never_touched() {
        let tmp = tempfile::tempdir().unwrap();
        // A folder of the user's: refused whole, with or without --overwrite.
        let user = tmp.path().join("mine");
        plant(&user.join("data").join("scan.ply"), "user");
        for overwrite in [false, true] {
            let e = DemoOutput::claim(&user, overwrite)
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains("not written by the demo"), "{e}");
        }
        assert_eq!(
            std::fs::read_to_string(user.join("data/scan.ply")).unwrap(),
            "user"
        );
        assert!(!user.join(MANIFEST).exists());

        // A demo folder: a re-run needs --overwrite and replaces only its own folders.
        let demo = tmp.path().join("demo");
        let mut out = DemoOutput::claim(&demo, false).unwrap();
        plant(&out.stage("data").unwrap().join("old.txt"), "demo");
        plant(&demo.join("notes").join("todo.txt"), "user");
        assert!(DemoOutput::claim(&demo, false).is_err());
        let mut again = DemoOutput::claim(&demo, true).unwrap();
        let data = again.stage("data").unwrap();
        assert!(data.is_dir() && !data.join("old.txt").exists());
        let e = again.stage("notes").err().unwrap().to_string();
        assert!(e.contains("left alone"), "{e}");
        assert_eq!(
            std::fs::read_to_string(demo.join("notes/todo.txt")).unwrap(),
            "user"
        );
    }
}
