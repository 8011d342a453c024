//! Still-image runs: a folder, a glob (`"A/*.jpg"`) or a numbered sequence
//! pattern (`f%04d.tiff`) to an ordered list of files.
//!
//! # Method
//! - A `%d` / `%0Nd` pattern lists the folder and keeps the names that match
//!   the prefix, a decimal number (exactly N digits for `%0Nd`) and the suffix;
//!   the numbers must be consecutive: a missing frame is an error naming it.
//! - A folder keeps its files with a still extension (`jpg`, `jpeg`, `tif`,
//!   `tiff`, `png`, any case); a glob uses the `glob` crate.
//! - Folders and globs are ordered by capture time (EXIF `DateTimeOriginal`
//!   with sub-seconds) when every JPEG has one and no two are equal, else by
//!   file name (TIFF/PNG have no capture time here).

use std::path::{Path, PathBuf};

use crate::Error;

const STILL_EXTENSIONS: [&str; 5] = ["jpg", "jpeg", "tif", "tiff", "png"];

fn is_still(p: &Path) -> bool {
    p.is_file()
        && p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| STILL_EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// True when `spec` is a folder, a glob or a sequence pattern rather than a
/// single file.
pub fn is_still_spec(spec: &str) -> bool {
    Path::new(spec).is_dir() || spec.contains(['*', '?', '[']) || parse_pattern(spec).is_some()
}

/// A `%0Nd` pattern: folder, prefix, digit count (None = any), suffix.
fn parse_pattern(spec: &str) -> Option<(PathBuf, String, Option<usize>, String)> {
    let path = Path::new(spec);
    let name = path.file_name()?.to_str()?;
    let i = name.find('%')?;
    let rest = &name[i + 1..];
    let d = rest.find('d')?;
    let width_s = &rest[..d];
    let width = if width_s.is_empty() {
        None
    } else {
        let w: usize = width_s.trim_start_matches('0').parse().ok()?;
        Some(w)
    };
    if !width_s.chars().all(|c| c.is_ascii_digit()) {
        return None;
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    Some((
        dir.to_path_buf(),
        name[..i].to_string(),
        width,
        rest[d + 1..].to_string(),
    ))
}

/// Expands a still spec to an ordered list of files.
///
/// # Arguments
/// * `spec`: a folder, a glob in quotes (`"A/*.jpg"`), a sequence pattern
///   (`A/f%04d.tiff`) or one file.
///
/// # Errors
/// [`Error::BadStillSpec`] when the spec matches nothing, a glob is malformed,
/// or a numbered sequence has a gap (the message names the missing file);
/// [`Error::Io`] when a folder cannot be listed.
///
/// # Example
/// ```
/// let dir = tempfile::tempdir()?;
/// for i in [1, 2, 3] {
///     std::fs::write(dir.path().join(format!("f{i:04}.tiff")), b"")?;
/// }
/// let spec = dir.path().join("f%04d.tiff");
/// let files = orchard_camera::list_stills(spec.to_str().ok_or("path")?)?;
/// assert_eq!(files.len(), 3);
/// assert!(files[0].ends_with("f0001.tiff"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn list_stills(spec: &str) -> Result<Vec<PathBuf>, Error> {
    let bad = |reason: String| Error::BadStillSpec {
        spec: spec.to_string(),
        reason,
    };
    let path = Path::new(spec);
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    if path.is_dir() {
        let rd = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
        let mut files: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| is_still(p))
            .collect();
        if files.is_empty() {
            return Err(bad(
                "the folder holds no still (jpg, jpeg, tif, tiff, png)".into()
            ));
        }
        order_by_capture_time(&mut files);
        return Ok(files);
    }
    if let Some((dir, prefix, width, suffix)) = parse_pattern(spec) {
        let rd = std::fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))?;
        let mut found: Vec<(u64, PathBuf)> = Vec::new();
        for e in rd.flatten() {
            let name = e.file_name();
            let Some(name) = name.to_str() else { continue };
            let Some(mid) = name
                .strip_prefix(prefix.as_str())
                .and_then(|r| r.strip_suffix(suffix.as_str()))
            else {
                continue;
            };
            if mid.is_empty()
                || !mid.chars().all(|c| c.is_ascii_digit())
                || width.is_some_and(|w| mid.len() != w)
            {
                continue;
            }
            if let Ok(k) = mid.parse::<u64>() {
                found.push((k, e.path()));
            }
        }
        if found.is_empty() {
            return Err(bad(format!(
                "no file matches the sequence pattern in {}",
                dir.display()
            )));
        }
        found.sort();
        for w in found.windows(2) {
            if w[1].0 != w[0].0 + 1 {
                let missing = w[0].0 + 1;
                let name = match width {
                    Some(n) => format!("{prefix}{missing:0n$}{suffix}"),
                    None => format!("{prefix}{missing}{suffix}"),
                };
                return Err(bad(format!(
                    "the sequence has a gap: {} is missing (between {} and {})",
                    dir.join(name).display(),
                    w[0].1.display(),
                    w[1].1.display()
                )));
            }
        }
        return Ok(found.into_iter().map(|f| f.1).collect());
    }
    if spec.contains(['*', '?', '[']) {
        let paths = glob::glob(spec).map_err(|e| bad(format!("bad glob: {e}")))?;
        let mut files: Vec<PathBuf> = paths
            .filter_map(Result::ok)
            .filter(|p| p.is_file())
            .collect();
        if files.is_empty() {
            return Err(bad("the glob matches no file".into()));
        }
        order_by_capture_time(&mut files);
        return Ok(files);
    }
    Err(bad("no such file or folder".into()))
}

/// Sorts by name, then by capture time when every file has a distinct one.
fn order_by_capture_time(files: &mut [PathBuf]) {
    files.sort();
    let times: Vec<Option<f64>> = files
        .iter()
        .map(|p| crate::exif::capture_time(p).and_then(|t| crate::exif::iso_seconds(&t)))
        .collect();
    if times.iter().all(Option::is_some) {
        let mut t: Vec<f64> = times.iter().flatten().copied().collect();
        t.sort_by(f64::total_cmp);
        if t.windows(2).all(|w| w[0] < w[1]) {
            let mut idx: Vec<usize> = (0..files.len()).collect();
            idx.sort_by(|&a, &b| times[a].unwrap_or(0.0).total_cmp(&times[b].unwrap_or(0.0)));
            let sorted: Vec<PathBuf> = idx.iter().map(|&i| files[i].clone()).collect();
            files.clone_from_slice(&sorted);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_parsing() {
        let (d, p, w, s) = parse_pattern("run/f%04d.tiff").unwrap_or_default();
        assert_eq!(
            (d, p.as_str(), w, s.as_str()),
            (PathBuf::from("run"), "f", Some(4), ".tiff")
        );
        let (_, p, w, _) = parse_pattern("img_%d.png").unwrap_or_default();
        assert_eq!((p.as_str(), w), ("img_", None));
        assert!(parse_pattern("plain.tiff").is_none());
    }

    #[test]
    fn gap_in_a_sequence_names_the_missing_file() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        for i in [0, 1, 3] {
            std::fs::write(dir.path().join(format!("f{i:04}.tiff")), b"")?;
        }
        let spec = dir.path().join("f%04d.tiff");
        let e = list_stills(spec.to_str().ok_or("path")?);
        match e {
            Err(Error::BadStillSpec { reason, .. }) => {
                assert!(reason.contains("f0002.tiff is missing"), "{reason}")
            }
            other => panic!("{other:?}"),
        }
        Ok(())
    }

    #[test]
    fn folder_and_glob_sort_by_name_without_capture_times() -> Result<(), Box<dyn std::error::Error>>
    {
        let dir = tempfile::tempdir()?;
        for n in ["b.png", "a.PNG", "c.txt", "d.tiff"] {
            std::fs::write(dir.path().join(n), b"")?;
        }
        let f = list_stills(dir.path().to_str().ok_or("path")?)?;
        let names: Vec<_> = f.iter().filter_map(|p| p.file_name()?.to_str()).collect();
        assert_eq!(names, ["a.PNG", "b.png", "d.tiff"]);
        let g = list_stills(dir.path().join("*.png").to_str().ok_or("path")?)?;
        assert_eq!(g.len(), 1);
        Ok(())
    }
}
