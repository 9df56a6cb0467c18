//! Output directories written whole or not at all: everything goes to a hidden sibling
//! (`.<name>.partial-<pid>`), renamed into place at the end, replacing an earlier output.
//! On any error the sibling is removed and the directory is left as it was.

use std::path::{Path, PathBuf};

/// Write one file whole or not at all: a hidden temporary beside it (`.<name>.partial`),
/// fsync'd, renamed over `path`, and the directory fsync'd. Whenever the process dies, `path`
/// holds the old bytes or the new ones.
///
/// Returns the path that failed and the error; the temporary is removed on failure.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), (PathBuf, std::io::Error)> {
    calib::files::write_atomically(path, bytes)
}

/// Fill `dir` through `fill(staging)`, then move it into place. `io` wraps file errors.
pub fn write_dir<T, E>(
    dir: &Path,
    fill: impl FnOnce(&Path) -> Result<T, E>,
    io: impl Fn(PathBuf, std::io::Error) -> E,
) -> Result<T, E> {
    let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let leaf = dir.file_name().map_or_else(|| "out".into(), |s| s.to_string_lossy().into_owned());
    let staging = parent.join(format!(".{leaf}.partial-{}", std::process::id()));
    let result = (|| {
        std::fs::create_dir_all(&staging).map_err(|e| io(staging.clone(), e))?;
        let value = fill(&staging)?;
        if dir.exists() {
            std::fs::remove_dir_all(dir).map_err(|e| io(dir.to_path_buf(), e))?;
        }
        std::fs::rename(&staging, dir).map_err(|e| io(dir.to_path_buf(), e))?;
        Ok(value)
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    result
}
