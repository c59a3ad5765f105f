//! `--shard I/N`: the I-th of N deterministic slices of the input scenarios, so that a job array
//! (Slurm, Kubernetes, any scheduler) can predict or evaluate a data set on many machines.
//!
//! A record belongs to the shard picked by a hash of its file's name and its index in the file:
//! the slices do not depend on the order of the file list or on the directories the files sit
//! in, every record is in exactly one shard, and the shards come out the same size to within
//! about the square root of their size. A shard decodes only its own records; it still reads
//! past the others' (a TFRecord has no index to seek with).

use crate::womd::{ScenarioRecord, WomdError, read_selected_scenarios};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Shard `index` of `count`, counted from 0 (as Slurm's `SLURM_ARRAY_TASK_ID` for
/// `--array=0-(N-1)` and Kubernetes' `JOB_COMPLETION_INDEX` are).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

#[derive(Debug, thiserror::Error)]
#[error("shard `{text}`: {reason}")]
pub struct ShardParseError {
    text: String,
    reason: &'static str,
}

impl FromStr for Shard {
    type Err = ShardParseError;

    fn from_str(text: &str) -> Result<Self, ShardParseError> {
        let bad = |reason| ShardParseError {
            text: text.to_string(),
            reason,
        };
        let (index, count) = text
            .split_once('/')
            .ok_or_else(|| bad("expected I/N, e.g. 0/8 for the first of 8"))?;
        let number = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad("I and N must be whole numbers"))
        };
        let shard = Self {
            index: number(index)?,
            count: number(count)?,
        };
        if shard.count == 0 {
            return Err(bad("N must be at least 1"));
        }
        if shard.index >= shard.count {
            return Err(bad("I counts from 0 and must be below N (0/N to N-1/N)"));
        }
        Ok(shard)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Whether record `record` of the file at `path` belongs to this shard.
    pub fn contains(&self, path: &Path, record: u64) -> bool {
        let name = path.file_name().unwrap_or(path.as_os_str());
        shard_of(name.as_encoded_bytes(), record, self.count) == self.index
    }
}

/// The shard of `count` that record `record` of the file named `name` belongs to.
fn shard_of(name: &[u8], record: u64, count: usize) -> usize {
    // FNV-1a over the name, then SplitMix64 over the name's hash and the index: fixed arithmetic,
    // so every machine (and every version of Rust) agrees.
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &byte in name {
        hash = (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    (splitmix64(hash ^ splitmix64(record)) % count as u64) as usize
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The scenarios of `inputs` in `shard` (all of them without one), in file order.
pub fn read_shard(
    inputs: &[PathBuf],
    shard: Option<Shard>,
) -> Result<impl Iterator<Item = Result<ScenarioRecord, WomdError>>, WomdError> {
    read_selected_scenarios(inputs, move |path, record| {
        shard.is_none_or(|shard| shard.contains(path, record))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_refuse_nonsense() {
        assert_eq!(
            "3/8".parse::<Shard>().unwrap(),
            Shard { index: 3, count: 8 }
        );
        assert_eq!(Shard { index: 3, count: 8 }.to_string(), "3/8");
        let error = |text: &str| text.parse::<Shard>().unwrap_err().to_string();
        assert_eq!(
            error("8/8"),
            "shard `8/8`: I counts from 0 and must be below N (0/N to N-1/N)"
        );
        assert_eq!(error("1/0"), "shard `1/0`: N must be at least 1");
        assert_eq!(
            error("3"),
            "shard `3`: expected I/N, e.g. 0/8 for the first of 8"
        );
        assert_eq!(error("a/4"), "shard `a/4`: I and N must be whole numbers");
    }

    #[test]
    fn every_record_is_in_one_shard_and_the_shards_are_even() {
        let count = 7;
        let mut sizes = vec![0usize; count];
        for file in 0..50 {
            let path = PathBuf::from(format!("/data/testing.tfrecord-{file:05}-of-00050"));
            for record in 0..200u64 {
                let owners: Vec<usize> = (0..count)
                    .filter(|&index| Shard { index, count }.contains(&path, record))
                    .collect();
                assert_eq!(owners.len(), 1, "{} record {record}", path.display());
                sizes[owners[0]] += 1;
                // The directory does not matter, only the name.
                let elsewhere = Path::new("/mnt/other").join(path.file_name().unwrap());
                assert!(
                    Shard {
                        index: owners[0],
                        count
                    }
                    .contains(&elsewhere, record)
                );
            }
        }
        // 10,000 records: about 1,429 per shard, within a few standard deviations (about 35).
        for size in sizes {
            assert!((1300..1560).contains(&size), "{size}");
        }
    }
}
