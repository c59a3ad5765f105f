//! Ctrl-C as users expect it. While long work listens ([`Listening`]: training, the demo), the
//! first Ctrl-C only asks it to stop at its next safe point (training saves a checkpoint and
//! says where); a second one, or the first with nothing listening, removes the temporary files
//! in flight ([`TempPath`]) and ends the process at once with the shell's 130.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, Once};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static LISTENERS: AtomicUsize = AtomicUsize::new(0);
static TEMPORARY: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());
static INSTALL: Once = Once::new();

/// The exit status of a process ended by Ctrl-C (128 + SIGINT).
pub const EXIT_INTERRUPTED: u8 = 130;

/// Installs the handler (once per process; later calls do nothing).
pub fn install() {
    INSTALL.call_once(|| {
        // Without a handler (another one is installed, as in a test harness), Ctrl-C keeps its
        // default meaning.
        let _ = ctrlc::set_handler(|| {
            let first = !REQUESTED.swap(true, Ordering::SeqCst);
            if first && LISTENERS.load(Ordering::SeqCst) > 0 {
                eprintln!(
                    "\ninterrupted: stopping at the next safe point (Ctrl-C again to abort at once)"
                );
                return;
            }
            remove_temporary_files();
            std::process::exit(EXIT_INTERRUPTED.into());
        });
    });
}

/// Whether Ctrl-C asked the work to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// Asks the work to stop, as Ctrl-C does (for tests and for callers with their own signals).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Forgets an earlier request (the next run in the same process starts afresh).
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
}

/// While alive, the first Ctrl-C sets [`requested`] instead of ending the process.
pub struct Listening(());

impl Listening {
    pub fn start() -> Self {
        install();
        LISTENERS.fetch_add(1, Ordering::SeqCst);
        Self(())
    }
}

impl Drop for Listening {
    fn drop(&mut self) {
        LISTENERS.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A temporary file or directory that Ctrl-C removes while this guard lives.
pub struct TempPath(PathBuf);

impl TempPath {
    pub fn new(path: &Path) -> Self {
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_owned());
        lock().insert(path.clone());
        Self(path)
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        lock().remove(&self.0);
    }
}

fn lock() -> std::sync::MutexGuard<'static, BTreeSet<PathBuf>> {
    // A panic elsewhere while holding the lock leaves the set itself intact.
    TEMPORARY.lock().unwrap_or_else(|e| e.into_inner())
}

fn remove_temporary_files() {
    for path in std::mem::take(&mut *lock()) {
        let _ = std::fs::remove_dir_all(&path).or_else(|_| std::fs::remove_file(&path));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_paths_are_registered_while_their_guard_lives() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(".x.tmp");
        {
            let _guard = TempPath::new(&path);
            assert!(lock().contains(&path));
        }
        assert!(!lock().contains(&path));
    }
}
