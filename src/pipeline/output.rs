//! The one guard of a command's output folder: it must be new or empty; everything is
//! written into a hidden sibling staging folder that is renamed onto it at the end, so a
//! folder that exists is complete and a failed command leaves nothing behind.
//!
//! Only the staging folder this process created is ever deleted: a non-empty output
//! folder is refused before anything is written, and one that fills up while the command
//! runs is left alone (the rename onto a non-empty folder fails).

use std::path::{Path, PathBuf};

/// Why an output folder cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The folder holds files the command did not write.
    #[error("{} already exists and is not empty", .0.display())]
    NotEmpty(PathBuf),
    /// A file (or anything but a folder) is at the path.
    #[error("{} exists and is not a folder", .0.display())]
    NotAFolder(PathBuf),
    /// The path has no final name to stage beside (`/`, `..`).
    #[error("{} is not a folder path", .0.display())]
    NotAFolderPath(PathBuf),
    /// The folder was filled by someone else while the command ran.
    #[error("{} appeared while the command ran; left alone", .0.display())]
    Appeared(PathBuf),
    #[error("{action} {}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> OutputError {
    let path = path.to_path_buf();
    move |source| OutputError::Io {
        action,
        path,
        source,
    }
}

/// An output folder claimed for writing: its staging folder exists and is this
/// process's. Dropped without [`NewOutput::commit`], the staging folder is removed.
#[derive(Debug)]
pub struct NewOutput {
    out: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl NewOutput {
    /// Whether `out` may be written: it does not exist or is an empty folder. Nothing is
    /// created (for commands that check their output before reading their inputs).
    pub fn check(out: &Path) -> Result<(), OutputError> {
        match std::fs::symlink_metadata(out) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(io("reading", out)(e)),
            Ok(meta) if !meta.is_dir() => Err(OutputError::NotAFolder(out.to_path_buf())),
            Ok(_) => {
                let mut entries = std::fs::read_dir(out).map_err(io("reading", out))?;
                match entries.next() {
                    None => Ok(()),
                    Some(_) => Err(OutputError::NotEmpty(out.to_path_buf())),
                }
            }
        }
    }

    /// Check `out` ([`NewOutput::check`]) and create its staging folder
    /// `.NAME.partial-PID` beside it (the parent folders created as needed).
    pub fn prepare(out: &Path) -> Result<Self, OutputError> {
        Self::check(out)?;
        let name = out
            .file_name()
            .ok_or_else(|| OutputError::NotAFolderPath(out.to_path_buf()))?
            .to_string_lossy()
            .into_owned();
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(io("creating", &parent))?;
        let pid = std::process::id();
        // `create_dir` fails on an existing folder, so the staging folder is always one this
        // call made; a leftover of the same name (a reused process id) is skipped, not reused.
        for attempt in 0u32.. {
            let staging = parent.join(match attempt {
                0 => format!(".{name}.partial-{pid}"),
                k => format!(".{name}.partial-{pid}-{k}"),
            });
            match std::fs::create_dir(&staging) {
                Ok(()) => {
                    return Ok(NewOutput {
                        out: out.to_path_buf(),
                        staging,
                        committed: false,
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt < 1000 => {}
                Err(e) => return Err(io("creating", &staging)(e)),
            }
        }
        unreachable!("the loop returns by its 1000th attempt")
    }

    /// Prepare `out`, run `write` into its staging folder and commit it: the whole
    /// life of an output folder for a job that writes it in one go.
    pub fn write_with<T>(
        out: &Path,
        write: impl FnOnce(&NewOutput) -> anyhow::Result<T>,
    ) -> anyhow::Result<T> {
        let claimed = Self::prepare(out)?;
        let value = write(&claimed)?;
        claimed.commit()?;
        Ok(value)
    }

    /// Where to write: the staging folder.
    pub fn staging(&self) -> &Path {
        &self.staging
    }

    /// Where the outputs end up.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// `path` (under the staging folder) as it will be once committed; other paths as
    /// they are.
    pub fn final_path(&self, path: &Path) -> PathBuf {
        match path.strip_prefix(&self.staging) {
            Ok(rel) => self.out.join(rel),
            Err(_) => path.to_path_buf(),
        }
    }

    /// Rename the staging folder onto the output folder (which may be an empty folder by
    /// now, never a non-empty one); returns the output folder.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        match Self::check(&self.out) {
            Ok(()) => {}
            Err(OutputError::NotEmpty(p) | OutputError::NotAFolder(p)) => {
                return Err(OutputError::Appeared(p));
            }
            Err(e) => return Err(e),
        }
        if let Err(e) = std::fs::rename(&self.staging, &self.out) {
            // Where a rename cannot replace an empty folder, remove it first (`remove_dir`
            // removes nothing but an empty folder).
            if !self.out.is_dir() {
                return Err(io("moving the outputs to", &self.out)(e));
            }
            std::fs::remove_dir(&self.out).map_err(|_| OutputError::Appeared(self.out.clone()))?;
            std::fs::rename(&self.staging, &self.out)
                .map_err(io("moving the outputs to", &self.out))?;
        }
        self.committed = true;
        Ok(self.out.clone())
    }
}

impl Drop for NewOutput {
    fn drop(&mut self) {
        if !self.committed {
            // Only the staging folder `prepare` created.
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_non_empty_folder_is_refused_by_name_and_left_alone() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("results");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("mine.txt"), "keep").unwrap();
        let e = NewOutput::prepare(&out).unwrap_err();
        assert!(matches!(e, OutputError::NotEmpty(_)), "{e:?}");
        let text = e.to_string();
        assert_eq!(text.lines().count(), 1, "{text}");
        assert!(text.contains(&out.display().to_string()), "{text}");
        assert!(text.contains("not empty"), "{text}");
        assert_eq!(
            std::fs::read_to_string(out.join("mine.txt")).unwrap(),
            "keep"
        );
        // No staging folder was made beside it.
        assert_eq!(listing(tmp.path()), ["results"]);
    }

    #[test]
    fn a_file_at_the_path_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("results");
        std::fs::write(&out, "a file").unwrap();
        let e = NewOutput::prepare(&out).unwrap_err();
        assert!(matches!(e, OutputError::NotAFolder(_)), "{e:?}");
        assert!(e.to_string().contains("results"), "{e}");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "a file");
        assert_eq!(listing(tmp.path()), ["results"]);
    }

    #[test]
    fn the_staging_folder_is_renamed_into_place() {
        let tmp = tempfile::tempdir().unwrap();
        for existing_empty in [false, true] {
            let out = tmp.path().join(format!("nested/out-{existing_empty}"));
            if existing_empty {
                std::fs::create_dir_all(&out).unwrap();
            }
            let claimed = NewOutput::prepare(&out).unwrap();
            let staging = claimed.staging().to_path_buf();
            assert!(staging.is_dir());
            assert_eq!(staging.parent(), out.parent());
            let name = staging.file_name().unwrap().to_string_lossy().into_owned();
            assert!(
                name.starts_with(&format!(".out-{existing_empty}.partial-")),
                "{name}"
            );
            let file = staging.join("a.txt");
            std::fs::write(&file, "done").unwrap();
            assert_eq!(claimed.final_path(&file), out.join("a.txt"));
            assert_eq!(claimed.commit().unwrap(), out);
            assert_eq!(std::fs::read_to_string(out.join("a.txt")).unwrap(), "done");
            assert!(!staging.exists());
        }
        assert_eq!(
            listing(&tmp.path().join("nested")),
            ["out-false", "out-true"]
        );
    }

    #[test]
    fn nothing_the_command_did_not_create_is_deleted() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        // A leftover staging folder of this process id (a reused id): skipped, not reused.
        let leftover = tmp
            .path()
            .join(format!(".out.partial-{}", std::process::id()));
        std::fs::create_dir(&leftover).unwrap();
        std::fs::write(leftover.join("old.txt"), "old").unwrap();

        // Dropped without a commit: only its own staging folder goes.
        let claimed = NewOutput::prepare(&out).unwrap();
        let staging = claimed.staging().to_path_buf();
        assert_ne!(staging, leftover);
        std::fs::write(staging.join("half.txt"), "half").unwrap();
        drop(claimed);
        assert!(!staging.exists());
        assert!(!out.exists());
        assert_eq!(
            std::fs::read_to_string(leftover.join("old.txt")).unwrap(),
            "old"
        );

        // The output folder filled while the command ran: the commit refuses and leaves
        // the newcomer's files; the staging folder is removed.
        let claimed = NewOutput::prepare(&out).unwrap();
        let staging = claimed.staging().to_path_buf();
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("theirs.txt"), "theirs").unwrap();
        let e = claimed.commit().unwrap_err();
        assert!(matches!(e, OutputError::Appeared(_)), "{e:?}");
        assert_eq!(
            std::fs::read_to_string(out.join("theirs.txt")).unwrap(),
            "theirs"
        );
        assert!(!staging.exists());
        assert_eq!(listing(&out), ["theirs.txt"]);
    }
}
