//! Ctrl-C, SIGTERM and SIGHUP as users and clusters expect them. While long work listens
//! ([`Listening`]: training, the demo), the first of these signals only asks it to stop at its
//! next safe point (training saves a checkpoint and says where); a second one, or the first with
//! nothing listening (`predict`, `eval`, ...), removes the temporary files in flight
//! ([`TempPath`]) and ends the process at once with the shell's status for the signal: 130 for
//! Ctrl-C (SIGINT), 143 for SIGTERM (what Slurm and Kubernetes send before they kill a preempted
//! job), 129 for SIGHUP (a closed terminal or SSH session).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};
use std::sync::{Mutex, Once};

/// The number of the first signal that asked the work to stop; 0 while none did.
static REQUESTED: AtomicI32 = AtomicI32::new(0);
static LISTENERS: AtomicUsize = AtomicUsize::new(0);
static TEMPORARY: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());
static INSTALL: Once = Once::new();

/// The exit status of a process ended by Ctrl-C (128 + SIGINT).
pub const EXIT_INTERRUPTED: u8 = 130;

/// The signals that stop recoat's work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGINT: Ctrl-C in a terminal.
    Interrupt,
    /// SIGTERM: `kill`, and what Slurm and Kubernetes send before they kill a job.
    Terminate,
    /// SIGHUP: the terminal or SSH session went away.
    HangUp,
}

impl Signal {
    const ALL: [Self; 3] = [Self::Interrupt, Self::Terminate, Self::HangUp];

    /// The POSIX number.
    fn number(self) -> i32 {
        match self {
            Self::Interrupt => 2,
            Self::Terminate => 15,
            Self::HangUp => 1,
        }
    }

    fn from_number(number: i32) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.number() == number)
    }

    /// The shell's status for a process this signal ended: 128 + the signal's number.
    pub fn exit_status(self) -> u8 {
        128 + self.number() as u8
    }

    /// How messages name it: `Ctrl-C`, `SIGTERM`, `SIGHUP`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Interrupt => "Ctrl-C",
            Self::Terminate => "SIGTERM",
            Self::HangUp => "SIGHUP",
        }
    }
}

/// Installs the handlers of the three signals (once per process; later calls do nothing).
pub fn install() {
    INSTALL.call_once(|| {
        // Both run the handler on a thread of their own, not inside the signal handler, so that
        // it may print, lock and exit. Where a signal cannot be caught (another Ctrl-C handler is
        // installed, as in a test harness) it keeps its default meaning. Ctrl-C goes through
        // ctrlc, which also knows Windows' console events.
        let _ = ctrlc::set_handler(|| received(Signal::Interrupt));
        #[cfg(unix)]
        if let Ok(mut signals) = signal_hook::iterator::Signals::new(
            [Signal::Terminate, Signal::HangUp].map(Signal::number),
        ) {
            let _ = std::thread::Builder::new()
                .name("signals".into())
                .spawn(move || {
                    for number in signals.forever() {
                        received(Signal::from_number(number).expect("a registered signal"));
                    }
                });
        }
    });
}

fn received(signal: Signal) {
    let first = REQUESTED
        .compare_exchange(0, signal.number(), Ordering::SeqCst, Ordering::SeqCst)
        .is_ok();
    if first && LISTENERS.load(Ordering::SeqCst) > 0 {
        let again = match signal {
            Signal::Interrupt => "Ctrl-C again to abort at once",
            _ => "a second signal aborts at once",
        };
        eprintln!(
            "\n{}: stopping at the next safe point ({again})",
            stop_cause(signal)
        );
        return;
    }
    // The registry stays locked until the process ends, so no thread creates a temporary file
    // after the removal (creation and registration happen under the same lock).
    let mut temporary = lock();
    for path in std::mem::take(&mut *temporary) {
        let _ = std::fs::remove_dir_all(&path).or_else(|_| std::fs::remove_file(&path));
    }
    eprintln!("\nstopped at once by {}", signal.name());
    std::process::exit(signal.exit_status().into());
}

/// What the acknowledgement calls the signal.
fn stop_cause(signal: Signal) -> String {
    match signal {
        Signal::Interrupt => "interrupted".into(),
        other => format!("{} received", other.name()),
    }
}

/// Whether a signal asked the work to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst) != 0
}

/// The signal that asked the work to stop, if one did.
pub fn signal() -> Option<Signal> {
    Signal::from_number(REQUESTED.load(Ordering::SeqCst))
}

/// Asks the work to stop, as Ctrl-C does (for tests and for callers with their own signals).
pub fn request() {
    let number = Signal::Interrupt.number();
    let _ = REQUESTED.compare_exchange(0, number, Ordering::SeqCst, Ordering::SeqCst);
}

/// Forgets an earlier request (the next run in the same process starts afresh).
pub fn clear() {
    REQUESTED.store(0, Ordering::SeqCst);
}

/// While alive, the first signal sets [`requested`] instead of ending the process.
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

/// A temporary file or directory that a signal ending the process removes while this guard
/// lives.
pub struct TempPath(PathBuf);

impl TempPath {
    /// Registers `path` before it is created.
    pub fn new(path: &Path) -> Self {
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_owned());
        lock().insert(path.clone());
        Self(path)
    }

    /// Creates a temporary file or directory whose name only `create` knows and registers the
    /// path `path_of` reads from it, in one step a signal cannot split.
    pub fn create<T>(
        create: impl FnOnce() -> std::io::Result<T>,
        path_of: impl FnOnce(&T) -> &Path,
    ) -> std::io::Result<(T, Self)> {
        let mut temporary = lock();
        let created = create()?;
        let path = path_of(&created);
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_owned());
        temporary.insert(path.clone());
        Ok((created, Self(path)))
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

    #[test]
    fn each_signal_has_the_shells_exit_status() {
        let statuses = Signal::ALL.map(Signal::exit_status);
        assert_eq!(statuses, [EXIT_INTERRUPTED, 143, 129]);
        for signal in Signal::ALL {
            assert_eq!(Signal::from_number(signal.number()), Some(signal));
        }
    }
}
