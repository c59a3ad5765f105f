//! Crash-safe output files: whatever instant the process dies at (a kill, a power cut, a full
//! disk), a file or directory recoat writes is either the previous complete version or the new
//! complete one.
//!
//! - [`write_atomically`]: a temporary file in the same directory, written, flushed to disk,
//!   given normal permissions (0644 before the umask, like any file recoat writes), renamed over
//!   the target, and the directory flushed so that the rename survives;
//! - [`publish_dir`] and [`recover_dir`]: the same for a directory (a checkpoint), which cannot
//!   be renamed over an existing one: the old one steps aside (`.NAME.old`) before the new one
//!   (`.NAME.tmp`, complete and flushed) takes its name, and a crash between the two renames is
//!   recognised and finished by the next writer; [`readable_dir`] finds the complete version for
//!   readers without touching anything.
//!
//! Temporary files are registered with [`crate::interrupt`], so that Ctrl-C removes them.
//!
//! Also how paths are shown in messages ([`shown`], [`shown_list`]): relative to the working
//! directory where they lie below it.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically (see the module documentation).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = parent(path);
    let mut builder = tempfile::Builder::new();
    builder.prefix(".recoat-").suffix(".tmp");
    // A temporary file is private (0600) by default; the output it becomes is not.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o644));
    }
    let (mut tmp, _removed_on_ctrl_c) =
        crate::interrupt::TempPath::create(|| builder.tempfile_in(dir), |t| t.path())?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    sync_dir(dir)
}

/// Flushes a file that something else (Burn's record writer) has written to disk.
pub fn sync_file(path: &Path) -> std::io::Result<()> {
    File::open(path)?.sync_all()
}

/// Flushes a directory's entries (the files created and renamed in it) to disk.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    // Only Unix lets a directory be opened and flushed; elsewhere renames are durable or there
    // is no way to ask.
    if cfg!(unix) {
        OpenOptions::new().read(true).open(dir)?.sync_all()?;
    }
    Ok(())
}

fn parent(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// The names of a published directory: `NAME`, the new version being written `.NAME.tmp`, the
/// old one stepping aside `.NAME.old`.
pub struct DirSlot {
    pub target: PathBuf,
    pub tmp: PathBuf,
    pub old: PathBuf,
}

impl DirSlot {
    pub fn new(parent: &Path, name: &str) -> Self {
        Self {
            target: parent.join(name),
            tmp: parent.join(format!(".{name}.tmp")),
            old: parent.join(format!(".{name}.old")),
        }
    }
}

/// Finishes or undoes a [`publish_dir`] that a crash interrupted, so that `target` is the last
/// complete version (or absent if there never was one). For the writer, before it writes again.
pub fn recover_dir(slot: &DirSlot) -> std::io::Result<()> {
    if slot.target.exists() {
        // Crashed after the swap (the old one is left), or while writing a new version.
        remove_dir_if_present(&slot.old)?;
        remove_dir_if_present(&slot.tmp)?;
    } else if slot.old.exists() {
        // Crashed between the two renames: the new version was complete before the old one
        // stepped aside.
        if slot.tmp.exists() {
            std::fs::rename(&slot.tmp, &slot.target)?;
            remove_dir_if_present(&slot.old)?;
        } else {
            std::fs::rename(&slot.old, &slot.target)?;
        }
    } else {
        // Crashed while writing the very first version: there is nothing to recover.
        remove_dir_if_present(&slot.tmp)?;
    }
    sync_dir(parent(&slot.target))
}

/// The complete version of a published directory, without changing anything (for readers,
/// which may run while a writer swaps versions): the target, or if a crash or a concurrent
/// swap is between its renames, the new version (or the old one).
pub fn readable_dir(slot: &DirSlot, complete: impl Fn(&Path) -> bool) -> Option<PathBuf> {
    if complete(&slot.target) {
        return Some(slot.target.clone());
    }
    [&slot.tmp, &slot.old]
        .into_iter()
        .find(|dir| slot.old.exists() && complete(dir))
        .cloned()
}

/// A file error's message with the path it concerns.
fn at(path: &Path) -> impl Fn(std::io::Error) -> std::io::Error + '_ {
    move |e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// Publishes the directory `write` fills as `slot.target`, atomically: `write` gets the empty
/// temporary directory, everything in it is flushed, then it replaces the previous version. On
/// an error the previous version is untouched and the temporary directory removed.
pub fn publish_dir<E: From<std::io::Error>>(
    slot: &DirSlot,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    recover_dir(slot).map_err(at(&slot.target))?;
    let _removed_on_ctrl_c = crate::interrupt::TempPath::new(&slot.tmp);
    std::fs::create_dir_all(&slot.tmp).map_err(at(&slot.tmp))?;
    let written = write(&slot.tmp).and_then(|()| {
        for entry in std::fs::read_dir(&slot.tmp).map_err(at(&slot.tmp))? {
            let path = entry.map_err(at(&slot.tmp))?.path();
            sync_file(&path).map_err(at(&path))?;
        }
        sync_dir(&slot.tmp).map_err(at(&slot.tmp))?;
        Ok(())
    });
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(&slot.tmp);
        return Err(e);
    }
    let swap = || -> std::io::Result<()> {
        if slot.target.exists() {
            std::fs::rename(&slot.target, &slot.old)?;
        }
        std::fs::rename(&slot.tmp, &slot.target)?;
        sync_dir(parent(&slot.target))?;
        remove_dir_if_present(&slot.old)
    };
    Ok(swap().map_err(at(&slot.target))?)
}

fn remove_dir_if_present(dir: &Path) -> std::io::Result<()> {
    match std::fs::remove_dir_all(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn version(dir: &Path) -> Option<String> {
        std::fs::read_to_string(dir.join("v")).ok()
    }

    fn publish(slot: &DirSlot, v: &str) -> std::io::Result<()> {
        publish_dir(slot, |dir| std::fs::write(dir.join("v"), v))
    }

    #[test]
    fn atomic_writes_replace_whole_files_with_normal_permissions() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.json");
        write_atomically(&path, b"one").unwrap();
        write_atomically(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "no temporary file left");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
            // A plain new file shows the umask (0666 less it); an atomic write is 0644 less it.
            let plain = dir.path().join("plain");
            std::fs::write(&plain, b"").unwrap();
            assert_eq!(mode(&path), 0o644 & mode(&plain), "{:o}", mode(&path));
        }
    }

    #[test]
    fn every_crash_point_of_a_swap_recovers_a_complete_version() {
        let dir = tempfile::tempdir().unwrap();
        let slot = DirSlot::new(dir.path(), "last");
        publish(&slot, "1").unwrap();
        assert_eq!(version(&slot.target).as_deref(), Some("1"));
        let complete = |d: &Path| d.join("v").is_file();

        // Crash while writing version 2: version 1 stays.
        std::fs::create_dir_all(&slot.tmp).unwrap();
        std::fs::write(slot.tmp.join("partial"), "x").unwrap();
        recover_dir(&slot).unwrap();
        assert_eq!(version(&slot.target).as_deref(), Some("1"));
        assert!(!slot.tmp.exists());

        // Crash between the renames (version 2 complete, version 1 aside): version 2 wins,
        // for readers before any recovery as well.
        std::fs::create_dir_all(&slot.tmp).unwrap();
        std::fs::write(slot.tmp.join("v"), "2").unwrap();
        std::fs::rename(&slot.target, &slot.old).unwrap();
        let read = readable_dir(&slot, complete).unwrap();
        assert_eq!(version(&read).as_deref(), Some("2"));
        recover_dir(&slot).unwrap();
        assert_eq!(version(&slot.target).as_deref(), Some("2"));
        assert!(!slot.old.exists() && !slot.tmp.exists());

        // Crash after the swap, before the old one was removed.
        std::fs::create_dir_all(&slot.old).unwrap();
        recover_dir(&slot).unwrap();
        assert!(!slot.old.exists());
        assert_eq!(version(&slot.target).as_deref(), Some("2"));

        // A failing write leaves the previous version and no temporary directory.
        let failed = publish_dir(&slot, |_| -> std::io::Result<()> {
            Err(std::io::Error::other("disk full"))
        });
        assert!(failed.is_err());
        assert_eq!(version(&slot.target).as_deref(), Some("2"));
        assert!(!slot.tmp.exists());
    }
}

/// A path relative to the working directory where it lies below it.
pub fn shown(path: &Path) -> String {
    let cwd = std::env::current_dir().unwrap_or_default();
    path.strip_prefix(&cwd)
        .unwrap_or(path)
        .display()
        .to_string()
}

/// Up to three paths and a count of the rest.
pub fn shown_list(paths: &[PathBuf]) -> String {
    let mut text = paths
        .iter()
        .take(3)
        .map(|p| shown(p))
        .collect::<Vec<_>>()
        .join(", ");
    if paths.len() > 3 {
        text.push_str(&format!(" and {} more", paths.len() - 3));
    }
    text
}
