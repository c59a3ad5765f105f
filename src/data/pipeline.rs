//! The streaming training pipeline: scenarios read from TFRecords, the agents of one type turned
//! into examples (features + raster) by worker threads ([`super::feed`]), a seeded shuffle
//! buffer, batches handed over a bounded channel so that the next batches are prepared while the
//! model trains on this one. Used when the examples do not fit the in-memory cache's budget
//! ([`super::cache`]).
//!
//! Deterministic for a given (seed, epoch): files are shuffled with the epoch's RNG, the
//! workers' scenarios are read back in an order fixed by the files alone, and the shuffle buffer
//! draws from the same RNG. That is what makes a resumed run end with the same weights as an
//! uninterrupted one, whatever the number of workers.
//!
//! A worker that fails or panics ends the epoch with an error naming the stage, the file and the
//! record, never with a silently short epoch.

use super::config::{DataConfig, DataError, DataStats};
use super::example::Example;
use super::feed::{Fed, ScenarioFeed};
use crate::features::{SampleFilter, build_samples};
use crate::womd::{AgentType, ScenarioReader, expand_inputs};
use crate::worker::catch_panic;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Counts scenarios and agents of the type without rasterising: the size of an epoch, and the
/// check that there is anything to train on.
pub fn scan_counts(inputs: &[PathBuf], agent_type: AgentType) -> Result<(usize, usize), DataError> {
    let mut scenarios = 0;
    let mut agents = 0;
    for path in expand_inputs(inputs)? {
        for record in ScenarioReader::open(&path)? {
            let Ok(record) = record else { continue };
            scenarios += 1;
            agents += build_samples(
                &record.scenario,
                &SampleFilter {
                    agent_type: Some(agent_type),
                    track_id: None,
                },
            )
            .samples
            .len();
        }
    }
    if agents == 0 {
        let inputs = inputs
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ");
        return Err(DataError::Empty {
            agent_type: agent_type.name(),
            inputs,
        });
    }
    Ok((scenarios, agents))
}

/// Every scenario's examples of `files`, in the feed's order; corrupt records go to `corrupt`
/// unless strict. Either callback returns `false` to stop; the result says whether every file
/// was read. A failing worker is an error naming the stage, the file and the record.
pub(super) fn for_each_scenario(
    files: Vec<PathBuf>,
    config: &DataConfig,
    stats: &mut DataStats,
    mut corrupt: impl FnMut(String) -> bool,
    mut examples: impl FnMut(Vec<Example>) -> bool,
) -> Result<bool, DataError> {
    for fed in ScenarioFeed::start(files, config) {
        match fed {
            Fed::Scenario {
                examples: built,
                skipped,
            } => {
                stats.scenarios += 1;
                stats.skipped_agents += skipped;
                stats.examples += built.len();
                if !examples(built) {
                    return Ok(false);
                }
            }
            Fed::Corrupt(line) => {
                if !corrupt(line) {
                    return Ok(false);
                }
            }
            Fed::Failed(e) => return Err(e),
        }
    }
    Ok(true)
}

enum Message {
    Batch(Vec<Example>),
    /// A corrupt record skipped, reported at once so an epoch cut short still counts it.
    Corrupt(String),
    Failed(DataError),
    Done(DataStats),
}

/// One epoch's batches, produced on a background thread.
pub struct EpochStream {
    receiver: Receiver<Message>,
    worker: Option<JoinHandle<()>>,
    stats: DataStats,
    finished: bool,
}

impl EpochStream {
    pub fn start(config: &DataConfig, seed: u64, epoch: usize) -> Result<Self, DataError> {
        let mut files = expand_inputs(&config.inputs)?;
        let mut rng = epoch_rng(seed, epoch);
        if config.shuffle_buffer > 1 {
            files.shuffle(&mut rng);
        }
        let (sender, receiver) = sync_channel(config.prefetch_batches.max(1));
        let config = config.clone();
        let worker = std::thread::Builder::new()
            .name("recoat-data".into())
            .spawn(move || {
                let outcome = catch_panic(|| produce(files, &config, rng, &sender));
                let message = match outcome {
                    Ok(Ok(Some(stats))) => Message::Done(stats),
                    // The consumer went away.
                    Ok(Ok(None)) => return,
                    Ok(Err(e)) => Message::Failed(e),
                    Err(message) => Message::Failed(DataError::Worker {
                        stage: "the data pipeline",
                        location: "its reader thread".into(),
                        message,
                    }),
                };
                let _ = sender.send(message);
            })
            .map_err(|e| DataError::Worker {
                stage: "starting the data pipeline",
                location: "its reader thread".into(),
                message: e.to_string(),
            })?;
        Ok(Self {
            receiver,
            worker: Some(worker),
            stats: DataStats::default(),
            finished: false,
        })
    }

    /// What the epoch met so far (the counts of scenarios and examples once it has ended).
    pub fn stats(&self) -> &DataStats {
        &self.stats
    }
}

/// The RNG of one epoch: files, shuffle buffer and the cache's order all draw from it.
pub(super) fn epoch_rng(seed: u64, epoch: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

impl Iterator for EpochStream {
    type Item = Result<Vec<Example>, DataError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.finished {
            return None;
        }
        loop {
            return match self.receiver.recv() {
                Ok(Message::Batch(batch)) => Some(Ok(batch)),
                Ok(Message::Corrupt(line)) => {
                    self.stats.corrupt_records.push(line);
                    continue;
                }
                Ok(Message::Failed(e)) => {
                    self.finished = true;
                    Some(Err(e))
                }
                Ok(Message::Done(stats)) => {
                    self.finished = true;
                    self.stats = DataStats {
                        corrupt_records: std::mem::take(&mut self.stats.corrupt_records),
                        ..stats
                    };
                    None
                }
                // The worker always says how it ended; silence means it died unannounced.
                Err(_) => {
                    self.finished = true;
                    Some(Err(DataError::Worker {
                        stage: "the data pipeline",
                        location: "its reader thread".into(),
                        message: "stopped without finishing the epoch".into(),
                    }))
                }
            };
        }
    }
}

impl Drop for EpochStream {
    fn drop(&mut self) {
        // Unblock the producer (its sends fail once the receiver is gone), then wait for it.
        let (_, dead) = sync_channel(0);
        drop(std::mem::replace(&mut self.receiver, dead));
        if let Some(worker) = self.worker.take() {
            let _ = worker.join();
        }
    }
}

/// Builds (on the feed's workers), shuffles and batches; `Ok(None)` once the consumer has gone
/// away.
fn produce(
    files: Vec<PathBuf>,
    config: &DataConfig,
    mut rng: ChaCha8Rng,
    out: &SyncSender<Message>,
) -> Result<Option<DataStats>, DataError> {
    let mut stats = DataStats::default();
    let mut buffer: Vec<Example> = Vec::new();
    let mut batch: Vec<Example> = Vec::with_capacity(config.batch_size);
    let shuffle = config.shuffle_buffer > 1;

    // Moves one example into the current batch, sending the batch when full; false once the
    // consumer has gone away.
    let emit = |example: Example, batch: &mut Vec<Example>| -> bool {
        batch.push(example);
        if batch.len() == config.batch_size {
            let full = std::mem::replace(batch, Vec::with_capacity(config.batch_size));
            return out.send(Message::Batch(full)).is_ok();
        }
        true
    };
    let read_all = for_each_scenario(
        files,
        config,
        &mut stats,
        |line| out.send(Message::Corrupt(line)).is_ok(),
        |examples| {
            buffer.extend(examples);
            while buffer.len() > config.shuffle_buffer {
                if !emit(take(&mut buffer, shuffle, &mut rng), &mut batch) {
                    return false;
                }
            }
            true
        },
    )?;
    if !read_all {
        return Ok(None);
    }
    while !buffer.is_empty() {
        if !emit(take(&mut buffer, shuffle, &mut rng), &mut batch) {
            return Ok(None);
        }
    }
    if !batch.is_empty() && !config.drop_last && out.send(Message::Batch(batch)).is_err() {
        return Ok(None);
    }
    Ok(Some(stats))
}

/// Takes a random example (shuffling) or the oldest one.
fn take(buffer: &mut Vec<Example>, shuffle: bool, rng: &mut ChaCha8Rng) -> Example {
    if shuffle {
        let i = rng.random_range(0..buffer.len());
        buffer.swap_remove(i)
    } else {
        buffer.remove(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::feed::tests::PANICKING_SCENARIO;
    use crate::womd::TfRecordWriter;

    #[test]
    fn a_panicking_worker_ends_the_epoch_with_an_error_naming_file_and_record() {
        let dir = tempfile::tempdir().unwrap();
        let synth = dir.path().join("synth");
        crate::synth::write_test_dataset(&synth, 3, 2, 1);
        // The same scenarios, the second renamed to the one that panics.
        let source = crate::womd::expand_inputs(&[synth]).unwrap().remove(0);
        let path = dir.path().join("faulty.tfrecord");
        let mut writer = TfRecordWriter::new(std::fs::File::create(&path).unwrap());
        for (index, record) in ScenarioReader::open(&source).unwrap().enumerate() {
            let mut scenario = record.unwrap().scenario;
            if index == 1 {
                scenario.id = PANICKING_SCENARIO.into();
            }
            writer.write_record(&scenario.encode()).unwrap();
        }
        drop(writer);
        let config = DataConfig {
            inputs: vec![path.clone()],
            agent_type: AgentType::Vehicle,
            batch_size: 2,
            shuffle_buffer: 0,
            chunk_scenarios: 2,
            workers: 2,
            prefetch_batches: 2,
            strict: false,
            drop_last: false,
            image_pool: None,
            cache_budget_bytes: 0,
        };
        let results: Vec<_> = EpochStream::start(&config, 1, 0).unwrap().collect();
        let error = results
            .iter()
            .find_map(|r| r.as_ref().err())
            .expect("the epoch ends with an error, not silently short")
            .to_string();
        assert!(
            error.contains("building features and rasters")
                && error.contains("faulty.tfrecord record 1")
                && error.contains("injected fault"),
            "{error}"
        );
        assert!(
            results.last().unwrap().is_err(),
            "nothing follows the error"
        );
    }
}
