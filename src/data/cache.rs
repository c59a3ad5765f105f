//! Training examples built once and kept in memory: when a training set's examples fit the byte
//! budget, every epoch after the first costs no reading, feature building or drawing, only a
//! reshuffle of indices. Above the budget, epochs stream ([`EpochStream`]).
//!
//! [`TrainingData::prepare`] makes the choice; [`TrainingData::epoch`] gives an epoch's batches
//! either way, in an order that depends only on (seed, epoch), so a resumed run sees the batches
//! an uninterrupted one would.

use super::config::{DataConfig, DataError, DataStats};
use super::example::Example;
use super::pipeline::{EpochStream, epoch_rng, for_each_scenario, scan_counts};
use crate::raster::RASTER_SIZE;
use crate::womd::expand_inputs;
use rand::seq::SliceRandom;

/// Every training example, in file order.
pub struct ExampleCache {
    examples: Vec<Example>,
    bytes: usize,
    stats: DataStats,
}

impl ExampleCache {
    /// Builds every example of `config`'s inputs; `None` as soon as they exceed
    /// `config.cache_budget_bytes` (what was built so far is dropped).
    pub fn build(
        config: &DataConfig,
        progress: Option<&indicatif::ProgressBar>,
    ) -> Result<Option<Self>, DataError> {
        let files = expand_inputs(&config.inputs)?;
        let mut cache = Self {
            examples: Vec::new(),
            bytes: 0,
            stats: DataStats::default(),
        };
        let mut corrupt = Vec::new();
        let mut stats = DataStats::default();
        let read_all = for_each_scenario(
            files,
            config,
            &mut stats,
            |line| {
                corrupt.push(line);
                true
            },
            |examples| {
                for example in examples {
                    cache.bytes += example.bytes();
                    cache.examples.push(example);
                }
                if let Some(bar) = progress {
                    bar.set_position(cache.examples.len() as u64);
                }
                cache.bytes <= config.cache_budget_bytes
            },
        )?;
        cache.stats = stats;
        cache.stats.corrupt_records = corrupt;
        cache.examples.shrink_to_fit();
        Ok(read_all.then_some(cache))
    }

    pub fn len(&self) -> usize {
        self.examples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.examples.is_empty()
    }

    /// Bytes the examples take.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// What building the cache met (corrupt records, skipped agents).
    pub fn stats(&self) -> &DataStats {
        &self.stats
    }

    /// The examples of one epoch in batches of `batch_size`, shuffled by the epoch's RNG; the
    /// last partial batch is dropped if `drop_last`.
    pub fn epoch(
        &self,
        batch_size: usize,
        drop_last: bool,
        seed: u64,
        epoch: usize,
    ) -> impl Iterator<Item = Vec<&Example>> {
        let mut order: Vec<usize> = (0..self.examples.len()).collect();
        order.shuffle(&mut epoch_rng(seed, epoch));
        let batch_size = batch_size.max(1);
        let batches = if drop_last {
            order.len() / batch_size
        } else {
            order.len().div_ceil(batch_size)
        };
        (0..batches).map(move |b| {
            order[b * batch_size..((b + 1) * batch_size).min(order.len())]
                .iter()
                .map(|&i| &self.examples[i])
                .collect()
        })
    }
}

/// The bytes one example of `config` takes in memory (see [`Example::bytes`]): the sample, the
/// raster at the model's resolution and a WOMD-length scenario id.
pub fn example_bytes(config: &DataConfig) -> usize {
    let image = config.image_pool.map_or(0, |pool| {
        let side = RASTER_SIZE as usize / pool.max(1);
        side * side * 3
    });
    std::mem::size_of::<Example>() + image + SCENARIO_ID_BYTES
}

/// WOMD scenario ids are 16 hex digits.
const SCENARIO_ID_BYTES: usize = 16;

/// A training set, in memory or streamed.
pub enum TrainingData {
    Cached(ExampleCache),
    Streamed {
        config: DataConfig,
        scenarios: usize,
        examples: usize,
    },
}

impl TrainingData {
    /// Counts the examples, then builds them all in memory if they fit the budget, else
    /// prepares to stream them every epoch.
    pub fn prepare(
        config: &DataConfig,
        progress: Option<&indicatif::ProgressBar>,
    ) -> Result<Self, DataError> {
        let (scenarios, examples) = scan_counts(&config.inputs, config.agent_type)?;
        if examples.saturating_mul(example_bytes(config)) <= config.cache_budget_bytes {
            if let Some(bar) = progress {
                bar.set_length(examples as u64);
            }
            if let Some(cache) = ExampleCache::build(config, progress)? {
                return Ok(Self::Cached(cache));
            }
        }
        Ok(Self::Streamed {
            config: config.clone(),
            scenarios,
            examples,
        })
    }

    /// Examples per epoch (agents of the type that got features; a streamed set may still skip
    /// a few that cannot be drawn).
    pub fn examples(&self) -> usize {
        match self {
            Self::Cached(cache) => cache.len(),
            Self::Streamed { examples, .. } => *examples,
        }
    }

    /// The batches of one epoch.
    pub fn epoch(
        &self,
        batch_size: usize,
        seed: u64,
        epoch: usize,
    ) -> Result<EpochBatches<'_>, DataError> {
        // With fewer examples than a batch, the one incomplete batch is the epoch.
        let drop_last = self.examples() >= batch_size;
        Ok(match self {
            Self::Cached(cache) => EpochBatches::Cached {
                batches: Box::new(cache.epoch(batch_size, drop_last, seed, epoch)),
                stats: cache.stats(),
            },
            Self::Streamed { config, .. } => EpochBatches::Streamed(EpochStream::start(
                &DataConfig {
                    batch_size,
                    drop_last,
                    ..config.clone()
                },
                seed,
                epoch,
            )?),
        })
    }
}

/// One epoch's batches, borrowed from the cache or streamed.
pub enum EpochBatches<'a> {
    Cached {
        batches: Box<dyn Iterator<Item = Vec<&'a Example>> + 'a>,
        stats: &'a DataStats,
    },
    Streamed(EpochStream),
}

/// A batch of examples, borrowed from the cache or owned from a stream.
pub enum Examples<'a> {
    Borrowed(Vec<&'a Example>),
    Owned(Vec<Example>),
}

impl Examples<'_> {
    pub fn refs(&self) -> Vec<&Example> {
        match self {
            Self::Borrowed(examples) => examples.clone(),
            Self::Owned(examples) => examples.iter().collect(),
        }
    }

    pub fn len(&self) -> usize {
        match self {
            Self::Borrowed(examples) => examples.len(),
            Self::Owned(examples) => examples.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl<'a> EpochBatches<'a> {
    /// What the epoch met (for a streamed epoch, complete once it has ended).
    pub fn stats(&self) -> &DataStats {
        match self {
            Self::Cached { stats, .. } => stats,
            Self::Streamed(stream) => stream.stats(),
        }
    }
}

impl<'a> Iterator for EpochBatches<'a> {
    type Item = Result<Examples<'a>, DataError>;

    fn next(&mut self) -> Option<Self::Item> {
        match self {
            Self::Cached { batches, .. } => batches.next().map(|b| Ok(Examples::Borrowed(b))),
            Self::Streamed(stream) => stream.next().map(|b| b.map(Examples::Owned)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::write_test_dataset;
    use crate::womd::AgentType;
    use std::collections::BTreeSet;

    fn config(dir: &std::path::Path, budget: usize) -> DataConfig {
        write_test_dataset(dir, 6, 21, 2);
        DataConfig {
            inputs: vec![dir.to_owned()],
            agent_type: AgentType::Vehicle,
            batch_size: 4,
            shuffle_buffer: 0,
            chunk_scenarios: 4,
            workers: 2,
            prefetch_batches: 2,
            strict: false,
            drop_last: false,
            image_pool: Some(4),
            cache_budget_bytes: budget,
        }
    }

    fn key(e: &Example) -> (String, i32) {
        (e.sample.scenario_id.clone(), e.sample.track_id)
    }

    #[test]
    fn the_cache_holds_exactly_the_streamed_examples() {
        let dir = tempfile::tempdir().unwrap();
        let config = config(dir.path(), usize::MAX);
        // File order, no shuffling: the stream's examples one after another.
        let streamed: Vec<Example> = EpochStream::start(&config, 1, 0)
            .unwrap()
            .flat_map(|batch| batch.unwrap())
            .collect();
        let cache = ExampleCache::build(&config, None).unwrap().unwrap();
        assert!(streamed.len() >= 10, "{} examples", streamed.len());
        assert_eq!(cache.examples, streamed);
        // Rasters at the model's resolution: 240 / 4 = 60 pixels a side.
        assert!(cache.examples.iter().all(|e| e.image.len() == 60 * 60 * 3));
        assert_eq!(
            cache.bytes(),
            streamed.iter().map(Example::bytes).sum::<usize>()
        );
    }

    #[test]
    fn every_epoch_is_a_new_permutation_given_by_seed_and_epoch() {
        let dir = tempfile::tempdir().unwrap();
        let config = config(dir.path(), usize::MAX);
        let cache = ExampleCache::build(&config, None).unwrap().unwrap();
        let order = |seed, epoch| -> Vec<(String, i32)> {
            cache
                .epoch(4, false, seed, epoch)
                .flatten()
                .map(key)
                .collect()
        };
        let first = order(7, 0);
        let all: BTreeSet<_> = cache.examples.iter().map(key).collect();
        for (seed, epoch) in [(7, 0), (7, 1), (8, 0)] {
            let epoch_order = order(seed, epoch);
            assert_eq!(epoch_order.len(), all.len(), "each example once");
            assert_eq!(epoch_order.iter().cloned().collect::<BTreeSet<_>>(), all);
        }
        assert_eq!(
            order(7, 0),
            first,
            "the same seed and epoch, the same order"
        );
        assert_ne!(order(7, 1), first, "reshuffled per epoch");
        assert_ne!(order(8, 0), first, "and per seed");
        // Batches of 4, the last partial one dropped on request.
        let batches: Vec<usize> = cache.epoch(4, true, 7, 0).map(|b| b.len()).collect();
        assert_eq!(batches.len(), all.len() / 4);
        assert!(batches.iter().all(|&n| n == 4));
    }

    #[test]
    fn examples_over_the_budget_are_streamed() {
        let dir = tempfile::tempdir().unwrap();
        let roomy = config(dir.path(), usize::MAX);
        let needed = ExampleCache::build(&roomy, None).unwrap().unwrap().bytes();
        let tight = DataConfig {
            cache_budget_bytes: needed - 1,
            ..roomy.clone()
        };
        assert!(ExampleCache::build(&tight, None).unwrap().is_none());
        assert!(matches!(
            TrainingData::prepare(&tight, None).unwrap(),
            TrainingData::Streamed { .. }
        ));
        let exact = DataConfig {
            cache_budget_bytes: needed,
            ..roomy
        };
        match TrainingData::prepare(&exact, None).unwrap() {
            TrainingData::Cached(cache) => assert_eq!(cache.bytes(), needed),
            TrainingData::Streamed { .. } => panic!("fits the budget exactly"),
        }
    }
}
