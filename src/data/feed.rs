//! Feeding many devices: the epoch's files are dealt to worker threads that read, decode and
//! turn scenarios into examples side by side, and are read back in one order that does not
//! depend on the number of workers; every batch is then dealt to the devices.
//!
//! The order: the epoch's files (shuffled anew every epoch) are taken in groups of
//! [`GROUP_FILES`], and within a group the files' records are interleaved, one record of each
//! file in turn. File `k` of a group belongs to worker `k % workers`, which reads its files of
//! the group in that same rotation and sends every scenario's examples down its own bounded
//! channel; the reading side takes each scenario from the worker whose file's turn it is. The
//! worker count changes the speed, never the order, so a run resumed with another worker count
//! still ends with the same weights.

use super::config::{DataConfig, DataError};
use super::example::{Example, build_examples};
use crate::raster::Rasterizer;
use crate::womd::ScenarioReader;
use crate::worker::catch_panic;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Files read side by side: the most workers that can be busy, and the open files per epoch.
pub const GROUP_FILES: usize = 64;

/// The slices of a batch for `devices` devices, in order: every example in exactly one slice,
/// the first `len % devices` slices one example longer than the rest.
pub fn split_batch<T>(examples: &[T], devices: usize) -> Vec<&[T]> {
    let devices = devices.max(1);
    let (base, extra) = (examples.len() / devices, examples.len() % devices);
    let mut rest = examples;
    (0..devices)
        .map(|i| {
            let (slice, tail) = rest.split_at(base + usize::from(i < extra));
            rest = tail;
            slice
        })
        .collect()
}

/// The worker threads a config asks for (0: one per core).
fn worker_count(config: &DataConfig) -> usize {
    match config.workers {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
}

/// One scenario's worth of the feed.
pub enum Fed {
    /// A scenario's examples and the number of its agents that could not be turned into one.
    Scenario {
        examples: Vec<Example>,
        skipped: usize,
    },
    /// A corrupt record, skipped.
    Corrupt(String),
    /// A file that cannot be opened, or a corrupt record in strict mode: nothing follows.
    Failed(DataError),
}

enum Message {
    Fed(Fed),
    /// The worker's current file has no more records.
    FileEnd,
}

/// The examples of an epoch's files, scenario by scenario, built by worker threads.
pub struct ScenarioFeed {
    receivers: Vec<Receiver<Message>>,
    workers: Vec<Option<JoinHandle<()>>>,
    /// Files in each group.
    group_sizes: Vec<usize>,
    group: usize,
    /// Files of the current group that have records left.
    alive: Vec<bool>,
    /// The file of the current group whose turn is next.
    turn: usize,
    done: bool,
}

impl ScenarioFeed {
    /// Starts the workers on `files`, in that order.
    pub fn start(files: Vec<PathBuf>, config: &DataConfig) -> Self {
        let groups: Vec<&[PathBuf]> = files.chunks(GROUP_FILES).collect();
        let workers = worker_count(config)
            .min(GROUP_FILES)
            .min(files.len())
            .max(1);
        let mut receivers = Vec::with_capacity(workers);
        let mut handles = Vec::with_capacity(workers);
        for w in 0..workers {
            let mine: Vec<Vec<PathBuf>> = groups
                .iter()
                .map(|g| g.iter().skip(w).step_by(workers).cloned().collect())
                .collect();
            let (sender, receiver) = sync_channel(config.chunk_scenarios.max(1));
            let config = config.clone();
            receivers.push(receiver);
            handles.push(Some(std::thread::spawn(move || {
                work(mine, &config, &sender)
            })));
        }
        let group_sizes: Vec<usize> = groups.iter().map(|g| g.len()).collect();
        Self {
            alive: vec![true; group_sizes.first().copied().unwrap_or(0)],
            receivers,
            workers: handles,
            group_sizes,
            group: 0,
            turn: 0,
            done: false,
        }
    }

    /// Why worker `w` stopped sending before its files were done (a panic while building
    /// examples is caught and named where it happens; this is anything else).
    fn worker_failure(&mut self, w: usize) -> DataError {
        let message = match self.workers[w].take().map(JoinHandle::join) {
            Some(Err(_)) => "panicked",
            _ => "stopped early",
        };
        DataError::Worker {
            stage: "the data pipeline",
            location: format!("worker thread {w}"),
            message: message.into(),
        }
    }
}

impl Iterator for ScenarioFeed {
    type Item = Fed;

    fn next(&mut self) -> Option<Fed> {
        while !self.done {
            if !self.alive.iter().any(|&a| a) {
                self.group += 1;
                match self.group_sizes.get(self.group) {
                    Some(&files) => (self.alive, self.turn) = (vec![true; files], 0),
                    None => self.done = true,
                }
                continue;
            }
            let file = self.turn;
            self.turn = (file + 1) % self.alive.len();
            if !self.alive[file] {
                continue;
            }
            let w = file % self.receivers.len();
            match self.receivers[w].recv() {
                Ok(Message::FileEnd) => self.alive[file] = false,
                Ok(Message::Fed(fed)) => {
                    self.done = matches!(fed, Fed::Failed(_));
                    return Some(fed);
                }
                Err(_) => {
                    self.done = true;
                    return Some(Fed::Failed(self.worker_failure(w)));
                }
            }
        }
        None
    }
}

impl Drop for ScenarioFeed {
    fn drop(&mut self) {
        // Unblock the workers (their sends fail once the receivers are gone), then wait for them.
        self.receivers.clear();
        for worker in self.workers.iter_mut().filter_map(Option::take) {
            let _ = worker.join();
        }
    }
}

/// Where a worker stands in one of its files.
enum Source {
    Unopened(PathBuf),
    Open(ScenarioReader),
    Ended,
}

/// One worker: its files of each group in rotation, one message per record and one at each
/// file's end; returns early once the reading side has gone away or after a failure.
fn work(groups: Vec<Vec<PathBuf>>, config: &DataConfig, out: &SyncSender<Message>) {
    let mut rasterizer = config.image_pool.map(|_| Rasterizer::new());
    for files in groups {
        let mut sources: Vec<Source> = files.into_iter().map(Source::Unopened).collect();
        while sources.iter().any(|s| !matches!(s, Source::Ended)) {
            for source in sources.iter_mut().filter(|s| !matches!(s, Source::Ended)) {
                let message = next_message(source, config, rasterizer.as_mut());
                let failed = matches!(message, Message::Fed(Fed::Failed(_)));
                if out.send(message).is_err() || failed {
                    return;
                }
            }
        }
    }
}

fn next_message(
    source: &mut Source,
    config: &DataConfig,
    rasterizer: Option<&mut Rasterizer>,
) -> Message {
    if let Source::Unopened(path) = source {
        match ScenarioReader::open(path) {
            Ok(reader) => *source = Source::Open(reader),
            Err(e) => return Message::Fed(Fed::Failed(e.into())),
        }
    }
    let Source::Open(reader) = source else {
        unreachable!("ended files are not read")
    };
    match reader.next() {
        None => {
            *source = Source::Ended;
            Message::FileEnd
        }
        Some(Ok(record)) => {
            let pool = config.image_pool.unwrap_or(1);
            let built = catch_panic(|| {
                #[cfg(test)]
                assert_ne!(
                    record.scenario.id,
                    tests::PANICKING_SCENARIO,
                    "injected fault"
                );
                let (examples, skipped) =
                    build_examples(&record.scenario, Some(config.agent_type), rasterizer);
                let examples = examples.into_iter().map(|e| e.pooled(pool)).collect();
                (examples, skipped)
            });
            match built {
                Ok((examples, skipped)) => Message::Fed(Fed::Scenario { examples, skipped }),
                Err(message) => Message::Fed(Fed::Failed(DataError::Worker {
                    stage: "building features and rasters",
                    location: format!(
                        "{} record {} (scenario {})",
                        record.path.display(),
                        record.index,
                        record.scenario.id
                    ),
                    message,
                })),
            }
        }
        Some(Err(e)) if config.strict => Message::Fed(Fed::Failed(e.into())),
        Some(Err(e)) => Message::Fed(Fed::Corrupt(crate::errors::chain(&e))),
    }
}

#[cfg(test)]
pub(super) mod tests {
    /// A scenario id on which building examples panics (in test builds only).
    pub const PANICKING_SCENARIO: &str = "fault-injection";
}
