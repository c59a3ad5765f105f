//! The training data pipeline: scenarios streamed from TFRecords, the agents of one type turned
//! into examples (features + raster) by worker threads, a seeded shuffle buffer, batches handed
//! over a bounded channel so the model never waits while a batch is being prepared.
//!
//! Deterministic for a given (seed, epoch): files are shuffled with the epoch's RNG, the workers'
//! scenarios are read back in an order fixed by the files alone (see [`super::feed`]), and the
//! shuffle buffer draws from the same RNG. That is what makes a resumed run end with the same
//! weights as an uninterrupted one.

use super::feed::{Fed, ScenarioFeed};
use crate::features::{AgentSample, SampleFilter, SceneIndex, build_samples};
use crate::raster::{RASTER_BYTES, Rasterizer, SceneGeometry};
use crate::womd::{AgentType, Scenario, ScenarioReader, WomdError, expand_inputs};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// One agent's sample and its 240x240 RGB raster (HWC bytes; empty for a model that does not
/// look at rasters).
#[derive(Debug, Clone)]
pub struct Example {
    pub sample: AgentSample,
    pub image: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DataConfig {
    pub inputs: Vec<PathBuf>,
    pub agent_type: AgentType,
    pub batch_size: usize,
    /// Examples held for shuffling; 0 or 1 keeps file order.
    pub shuffle_buffer: usize,
    /// Scenarios each worker prepares ahead of the batches.
    pub chunk_scenarios: usize,
    /// Worker threads reading, decoding and building examples (0: one per core); see
    /// [`super::feed`].
    pub workers: usize,
    /// Batches prepared ahead of the model.
    pub prefetch_batches: usize,
    /// Stop at the first corrupt record instead of counting and skipping it.
    pub strict: bool,
    /// Drop a last incomplete batch (training) or keep it (validation, prediction).
    pub drop_last: bool,
    /// Draw the rasters (a model without the image encoder does not need them).
    pub rasters: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error(transparent)]
    Womd(#[from] WomdError),
    #[error("data worker failed: {0}")]
    Worker(String),
    #[error("no {agent_type} agents to predict in {inputs}")]
    Empty {
        agent_type: &'static str,
        inputs: String,
    },
}

/// What one pass over the data met.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DataStats {
    pub scenarios: usize,
    pub examples: usize,
    pub skipped_agents: usize,
    /// One line per corrupt record skipped (file, record, offset, reason).
    pub corrupt_records: Vec<String>,
}

/// Examples for the agents of `agent_type` (all types if `None`) to predict in one scenario,
/// with rasters unless `rasterizer` is `None`; also the number of agents skipped.
pub fn build_examples(
    scenario: &Scenario,
    agent_type: Option<AgentType>,
    rasterizer: Option<&mut Rasterizer>,
) -> (Vec<Example>, usize) {
    let set = SceneIndex::new(scenario).samples(&SampleFilter {
        agent_type,
        track_id: None,
    });
    let mut skipped = set.skipped.total();
    let Some(rasterizer) = rasterizer.filter(|_| !set.samples.is_empty()) else {
        let examples = set.samples.into_iter().map(|sample| Example {
            sample,
            image: Vec::new(),
        });
        return (examples.collect(), skipped);
    };
    let geometry = SceneGeometry::new(scenario);
    let mut examples = Vec::with_capacity(set.samples.len());
    for sample in set.samples {
        let mut image = vec![0u8; RASTER_BYTES];
        match rasterizer.render(&geometry, &sample, &mut image) {
            Ok(_) => examples.push(Example { sample, image }),
            // The features were built, so this is a scene the raster cannot show: count it.
            Err(_) => skipped += 1,
        }
    }
    (examples, skipped)
}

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
}

impl EpochStream {
    pub fn start(config: &DataConfig, seed: u64, epoch: usize) -> Result<Self, DataError> {
        let mut files = expand_inputs(&config.inputs)?;
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        if config.shuffle_buffer > 1 {
            files.shuffle(&mut rng);
        }
        let (sender, receiver) = sync_channel(config.prefetch_batches.max(1));
        let config = config.clone();
        let worker = std::thread::spawn(move || produce(files, &config, rng, &sender));
        Ok(Self {
            receiver,
            worker: Some(worker),
            stats: DataStats::default(),
        })
    }

    /// What the epoch met so far (the counts of scenarios and examples once it has ended).
    pub fn stats(&self) -> &DataStats {
        &self.stats
    }
}

impl Iterator for EpochStream {
    type Item = Result<Vec<Example>, DataError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            return match self.receiver.recv() {
                Ok(Message::Batch(batch)) => Some(Ok(batch)),
                Ok(Message::Corrupt(line)) => {
                    self.stats.corrupt_records.push(line);
                    continue;
                }
                Ok(Message::Failed(e)) => Some(Err(e)),
                Ok(Message::Done(stats)) => {
                    self.stats = DataStats {
                        corrupt_records: std::mem::take(&mut self.stats.corrupt_records),
                        ..stats
                    };
                    None
                }
                Err(_) => None,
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

/// Builds (on the feed's workers), shuffles and batches; returns early once the consumer has
/// gone away.
fn produce(
    files: Vec<PathBuf>,
    config: &DataConfig,
    mut rng: ChaCha8Rng,
    out: &SyncSender<Message>,
) {
    let mut stats = DataStats::default();
    let mut buffer: Vec<Example> = Vec::new();
    let mut batch: Vec<Example> = Vec::with_capacity(config.batch_size);

    // Moves one example into the current batch, sending the batch when full.
    let emit = |example: Example, batch: &mut Vec<Example>| -> bool {
        batch.push(example);
        if batch.len() == config.batch_size {
            let full = std::mem::replace(batch, Vec::with_capacity(config.batch_size));
            return out.send(Message::Batch(full)).is_ok();
        }
        true
    };

    for fed in ScenarioFeed::start(files, config) {
        match fed {
            Fed::Scenario { examples, skipped } => {
                stats.scenarios += 1;
                stats.skipped_agents += skipped;
                stats.examples += examples.len();
                buffer.extend(examples);
            }
            Fed::Corrupt(line) => {
                if out.send(Message::Corrupt(line)).is_err() {
                    return;
                }
            }
            Fed::Failed(e) => {
                let _ = out.send(Message::Failed(e));
                return;
            }
        }
        while buffer.len() > config.shuffle_buffer {
            let example = take(&mut buffer, config.shuffle_buffer > 1, &mut rng);
            if !emit(example, &mut batch) {
                return;
            }
        }
    }
    while !buffer.is_empty() {
        let example = take(&mut buffer, config.shuffle_buffer > 1, &mut rng);
        if !emit(example, &mut batch) {
            return;
        }
    }
    if !batch.is_empty() && !config.drop_last && out.send(Message::Batch(batch)).is_err() {
        return;
    }
    let _ = out.send(Message::Done(stats));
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
