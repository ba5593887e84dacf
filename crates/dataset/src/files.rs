//! Files inside a dataset folder: their manifest paths (relative, `/`-separated, never
//! leaving the folder), media types, and copying inputs in without moving them.

use std::path::{Component, Path, PathBuf};

use crate::error::{DatasetError, io};

/// The media type a file's extension stands for.
pub fn media_type(path: &str) -> &'static str {
    let extension = path.rsplit_once('.').map_or("", |(_, e)| e);
    match extension.to_ascii_lowercase().as_str() {
        "mcap" => "application/x-mcap",
        "toml" => "application/toml",
        "yaml" | "yml" => "application/yaml",
        "json" => "application/json",
        "ply" => "application/x-ply",
        "pcd" => "application/x-pcd",
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "svg" => "image/svg+xml",
        "rrd" => "application/x-rerun",
        "md" => "text/markdown",
        "html" => "text/html",
        _ => "application/octet-stream",
    }
}

/// `path` under `dir` as a manifest path: relative, `/`-separated.
pub fn manifest_path(dir: &Path, path: &Path) -> Option<String> {
    let relative = path.strip_prefix(dir).ok()?;
    let parts: Vec<String> = relative
        .components()
        .map(|c| match c {
            Component::Normal(name) => name.to_str().map(str::to_owned),
            _ => None,
        })
        .collect::<Option<_>>()?;
    (!parts.is_empty()).then(|| parts.join("/"))
}

/// Where manifest entry `entry` lives under `dir`, refusing entries that would leave it: an
/// absolute path, `..`, an empty or `.` component, a backslash, or a symbolic link on the way.
pub fn resolve(dir: &Path, entry: &str) -> Result<PathBuf, DatasetError> {
    let refuse = |reason| DatasetError::UnsafePath {
        entry: entry.to_owned(),
        dir: dir.to_path_buf(),
        reason,
    };
    if entry.starts_with('/') || entry.contains('\\') || entry.contains('\0') {
        return Err(refuse(
            "absolute paths, backslashes and NUL are not allowed",
        ));
    }
    let mut path = dir.to_path_buf();
    for part in entry.split('/') {
        match part {
            "" | "." => return Err(refuse("empty and `.` components are not allowed")),
            ".." => return Err(refuse("`..` is not allowed")),
            _ => {}
        }
        path.push(part);
        if std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_symlink()) {
            return Err(refuse("a symbolic link is on its way"));
        }
    }
    Ok(path)
}

/// Puts `source` at `target`: a hard link when both are on one file system, else a copy. The
/// source is never moved or changed.
pub fn link_or_copy(source: &Path, target: &Path) -> Result<(), DatasetError> {
    if let Some(parent) = target.parent() {
        std::fs::create_dir_all(parent).map_err(io(parent))?;
    }
    if std::fs::hard_link(source, target).is_ok() {
        return Ok(());
    }
    std::fs::copy(source, target).map_err(io(source))?;
    Ok(())
}

/// Every regular file under `dir`, sorted; symbolic links are listed too (as files), so a
/// verify sees them as unexpected rather than following them.
pub fn walk(dir: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    let mut found = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(folder) = pending.pop() {
        for entry in std::fs::read_dir(&folder).map_err(io(&folder))? {
            let entry = entry.map_err(io(&folder))?;
            let kind = entry.file_type().map_err(io(&entry.path()))?;
            if kind.is_dir() {
                pending.push(entry.path());
            } else {
                found.push(entry.path());
            }
        }
    }
    found.sort();
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_leaving_the_folder_are_refused() {
        let dir = tempfile::tempdir().expect("temp dir");
        for bad in [
            "/etc/passwd",
            "../x",
            "a/../../x",
            "a//b",
            "./a",
            "a\\b",
            "",
        ] {
            assert!(resolve(dir.path(), bad).is_err(), "{bad:?} accepted");
        }
        std::os::unix::fs::symlink("/tmp", dir.path().join("link")).expect("symlink");
        assert!(
            resolve(dir.path(), "link/x").is_err(),
            "a link was followed"
        );
        assert_eq!(
            resolve(dir.path(), "raw/a.mcap").expect("a plain entry"),
            dir.path().join("raw").join("a.mcap")
        );
    }

    #[test]
    fn manifest_paths_are_relative_with_slashes() {
        let dir = Path::new("/data/set");
        assert_eq!(
            manifest_path(dir, Path::new("/data/set/raw/a.mcap")).as_deref(),
            Some("raw/a.mcap")
        );
        assert_eq!(manifest_path(dir, Path::new("/elsewhere/a")), None);
        assert_eq!(media_type("ply/sweep_0001.PLY"), "application/x-ply");
    }
}
