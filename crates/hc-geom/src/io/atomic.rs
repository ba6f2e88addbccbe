use std::io::Write;
use std::path::Path;

use crate::error::{GeomError, Result};

/// Write `bytes` to `path` atomically: to a temporary file in the same directory, flushed
/// and synced, then renamed over `path`. A crash leaves the old file or none, never half a
/// file. Parent directories are created.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Like [`write_atomic`], with the contents produced by `write` into a buffered writer.
pub fn write_atomic_with(
    path: impl AsRef<Path>,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    let path = path.as_ref();
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| GeomError::io(dir, e))?;
    let name = path.file_name().ok_or_else(|| {
        GeomError::InvalidArgument(format!("{} is not a file path", path.display()))
    })?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        GeomError::io(path, e)
    })
}

/// For a file name a killed writer may have left (`.NAME.tmpPID`, the temporary name of
/// [`write_atomic`]), the target `NAME` and the writer's process id.
pub fn temporary_target(file_name: &str) -> Option<(&str, u32)> {
    let (target, pid) = file_name.strip_prefix('.')?.rsplit_once(".tmp")?;
    // Only digits: `u32::from_str` would also take a leading `+`.
    if target.is_empty() || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((target, pid.parse().ok()?))
}

/// Whether process `pid` may still be running. Only Linux's `/proc` can say that it is not;
/// elsewhere every process counts as running, so callers that clear what stopped
/// processes left clear nothing.
pub fn process_may_run(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// Remove from `dir` the temporary files of [`write_atomic`] that a stopped process left for
/// the targets `ours` accepts (this process's id counts as stopped: it is for callers that
/// have written nothing there yet). Nothing else is touched. Returns the removed paths.
pub fn clear_stale_temporaries(dir: &Path, ours: impl Fn(&str) -> bool) -> Vec<std::path::PathBuf> {
    let me = std::process::id();
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return removed;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some((target, pid)) = temporary_target(&name) else {
            continue;
        };
        let stopped = pid == me || !process_may_run(pid);
        let plain = e.file_type().is_ok_and(|t| t.is_file());
        if ours(target) && stopped && plain && std::fs::remove_file(e.path()).is_ok() {
            removed.push(e.path());
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_and_stale_ones_are_told_apart() {
        assert_eq!(temporary_target(".a.json.tmp12"), Some(("a.json", 12)));
        for name in [
            "a.json.tmp12",
            ".a.json.tmp",
            ".a.json.tmp+1",
            ".a.json.tmpx",
            "..tmp3",
        ] {
            assert_eq!(temporary_target(name), None, "{name}");
        }
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // A finished child is a stopped process; this one is running (and counts as
        // stopped only for its own id).
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let parent = std::os::unix::process::parent_id();
        for name in [
            format!(".latest.json.tmp{dead}"),
            format!(".latest.json.tmp{parent}"),
            format!(".other.json.tmp{dead}"),
            "latest.json".to_string(),
        ] {
            std::fs::write(d.join(name), b"x").unwrap();
        }
        let removed = clear_stale_temporaries(d, |n| n == "latest.json");
        assert_eq!(removed, [d.join(format!(".latest.json.tmp{dead}"))]);
        let mut left: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        let mut want = vec![
            format!(".latest.json.tmp{parent}"),
            format!(".other.json.tmp{dead}"),
            "latest.json".to_string(),
        ];
        want.sort();
        assert_eq!(left, want);
    }
}
