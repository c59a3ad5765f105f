//! Turns command-line inputs (files, directories, globs) into a sorted list of TFRecord files.

use super::WomdError;
use std::path::{Path, PathBuf};

/// Whether a file name looks like a TFRecord: `x.tfrecord`, `x.tfrecords` or sharded
/// `training.tfrecord-00000-of-01000`.
pub fn is_tfrecord_name(path: &Path) -> bool {
    path.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
        n.ends_with(".tfrecord") || n.ends_with(".tfrecords") || n.contains(".tfrecord-")
    })
}

/// Expands each input: a file is taken as is, a directory gives its TFRecord files (sorted,
/// not recursive), anything else is read as a glob pattern that must match at least one file.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, WomdError> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_file() {
            files.push(input.clone());
        } else if input.is_dir() {
            let entries = std::fs::read_dir(input).map_err(|source| WomdError::Io {
                path: input.clone(),
                source,
            })?;
            let mut found: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && is_tfrecord_name(p))
                .collect();
            if found.is_empty() {
                return Err(WomdError::Missing(input.join("*.tfrecord*")));
            }
            found.sort();
            files.extend(found);
        } else {
            let pattern = input.to_string_lossy();
            let paths = glob::glob(&pattern).map_err(|e| WomdError::Pattern {
                pattern: pattern.to_string(),
                reason: e.to_string(),
            })?;
            let mut found: Vec<PathBuf> = paths
                .filter_map(Result::ok)
                .filter(|p| p.is_file())
                .collect();
            if found.is_empty() {
                return Err(WomdError::Missing(input.clone()));
            }
            found.sort();
            files.extend(found);
        }
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sharded_names_are_tfrecords() {
        assert!(is_tfrecord_name(Path::new(
            "a/training.tfrecord-00000-of-01000"
        )));
        assert!(is_tfrecord_name(Path::new("x.tfrecord")));
        assert!(!is_tfrecord_name(Path::new("x.json")));
    }

    #[test]
    fn directories_globs_and_missing_paths() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "b.tfrecord-00001-of-00002",
            "a.tfrecord-00000-of-00002",
            "notes.txt",
        ] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        let from_dir = expand_inputs(&[dir.path().to_owned()]).unwrap();
        let names: Vec<_> = from_dir
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap())
            .collect();
        assert_eq!(
            names,
            ["a.tfrecord-00000-of-00002", "b.tfrecord-00001-of-00002"]
        );
        let from_glob = expand_inputs(&[dir.path().join("b.tfrecord-*")]).unwrap();
        assert_eq!(from_glob.len(), 1);
        let missing = expand_inputs(&[dir.path().join("nothing-*.tfrecord")]).unwrap_err();
        assert!(
            missing.to_string().contains("nothing-*.tfrecord"),
            "{missing}"
        );
    }
}
