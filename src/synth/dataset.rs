//! Writing a synthetic dataset as TFRecord shards, all or nothing.

use super::generate_scenario;
use crate::womd::TfRecordWriter;
use indicatif::ProgressBar;
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What [`write_dataset`] writes: `scenarios` scenarios from `seed`, over `shards` files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SynthConfig {
    pub scenarios: usize,
    pub seed: u64,
    pub shards: usize,
}

/// Why a dataset was not written; I/O errors name the file or directory.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("nothing to synthesise: the number of scenarios must be at least 1")]
    NoScenarios,
    #[error("the number of shards must be at least 1")]
    NoShards,
    /// Readers reject empty shards, so there must be a scenario for every shard.
    #[error("{shards} shards for {scenarios} scenarios would leave shards empty")]
    TooManyShards { shards: usize, scenarios: usize },
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl SynthConfig {
    fn check(&self) -> Result<(), SynthError> {
        match (self.scenarios, self.shards) {
            (0, _) => Err(SynthError::NoScenarios),
            (_, 0) => Err(SynthError::NoShards),
            (scenarios, shards) if shards > scenarios => {
                Err(SynthError::TooManyShards { shards, scenarios })
            }
            _ => Ok(()),
        }
    }

    /// The scenario indices of shard `shard`: contiguous blocks whose sizes differ by at most one.
    fn shard_indices(&self, shard: usize) -> std::ops::Range<usize> {
        // In u128 so that no scenario count can overflow the product.
        let bound = |k: usize| (k as u128 * self.scenarios as u128 / self.shards as u128) as usize;
        bound(shard)..bound(shard + 1)
    }
}

/// Where shard `shard` of `shards` goes: `out_dir/synthetic.tfrecord-00000-of-0000K`.
pub fn shard_path(out_dir: &Path, shard: usize, shards: usize) -> PathBuf {
    out_dir.join(format!("synthetic.tfrecord-{shard:05}-of-{shards:05}"))
}

/// Writes `out_dir/synthetic.tfrecord-00000-of-0000K` shards (K = shards), scenarios spread in
/// contiguous blocks (reading the shards in order gives indices 0, 1, ...).
///
/// Each shard is written to a temporary file in out_dir and renamed into place only when all
/// are complete; on any error the temporary files (and shards already renamed) are removed, so
/// no partial output is left behind. Creates out_dir if needed. Same config => byte-identical
/// files. Generation is parallel (rayon) but output order is deterministic. `progress`
/// advances by one per scenario.
/// A small synthetic data set for the crate's unit tests: `scenarios` scenarios of `seed` in
/// `shards` files under `dir`.
#[cfg(test)]
pub(crate) fn write_test_dataset(dir: &Path, scenarios: usize, seed: u64, shards: usize) {
    let config = SynthConfig {
        scenarios,
        seed,
        shards,
    };
    write_dataset(dir, &config, None).expect("a synthetic data set is written");
}

pub fn write_dataset(
    out_dir: &Path,
    config: &SynthConfig,
    progress: Option<&ProgressBar>,
) -> Result<Vec<PathBuf>, SynthError> {
    config.check()?;
    std::fs::create_dir_all(out_dir).map_err(|source| SynthError::Io {
        path: out_dir.to_owned(),
        source,
    })?;
    let finals: Vec<PathBuf> = (0..config.shards)
        .map(|k| shard_path(out_dir, k, config.shards))
        .collect();
    let temporaries: Vec<PathBuf> = (0..config.shards)
        .map(|k| {
            out_dir.join(format!(
                ".synthetic-{k:05}-of-{:05}.partial-{}",
                config.shards,
                std::process::id()
            ))
        })
        .collect();
    let mut renamed = 0;
    let outcome = (0..config.shards)
        .try_for_each(|k| write_shard(&temporaries[k], config, k, progress))
        .and_then(|()| {
            for (temporary, path) in temporaries.iter().zip(&finals) {
                std::fs::rename(temporary, path).map_err(|source| SynthError::Io {
                    path: path.clone(),
                    source,
                })?;
                renamed += 1;
            }
            Ok(())
        });
    if let Err(error) = outcome {
        for path in finals.iter().take(renamed).chain(&temporaries[renamed..]) {
            // Best effort: the original error is what matters; a missing file is fine.
            let _ = std::fs::remove_file(path);
        }
        return Err(error);
    }
    Ok(finals)
}

fn write_shard(
    path: &Path,
    config: &SynthConfig,
    shard: usize,
    progress: Option<&ProgressBar>,
) -> Result<(), SynthError> {
    let io_error = |source| SynthError::Io {
        path: path.to_owned(),
        source,
    };
    let file = File::create(path).map_err(io_error)?;
    let mut writer = TfRecordWriter::new(BufWriter::new(file));
    // Bounded batches keep memory flat while every core generates.
    let batch = (rayon::current_num_threads() * 4).max(8);
    let indices = config.shard_indices(shard);
    for start in indices.clone().step_by(batch) {
        let records: Vec<Vec<u8>> = (start..indices.end.min(start.saturating_add(batch)))
            .into_par_iter()
            .map(|index| {
                let bytes = generate_scenario(config.seed, index).encode();
                if let Some(bar) = progress {
                    bar.inc(1);
                }
                bytes
            })
            .collect();
        for record in &records {
            writer.write_record(record).map_err(io_error)?;
        }
    }
    let mut buffered = writer.into_inner();
    buffered.flush().map_err(io_error)?;
    let file = buffered
        .into_inner()
        .map_err(|e| io_error(e.into_error()))?;
    file.sync_all().map_err(io_error)
}
