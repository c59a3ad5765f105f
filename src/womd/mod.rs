//! WOMD reading and writing: TFRecord framing, the prost types generated from `proto/`, and the
//! compact typed [`Scenario`] view every later stage works on. Reads both WOMD formats, told
//! apart per record: Scenario protos (`scenario/` files) and tf.Examples (`tf_example/` files).
//! Knows nothing of tensors or images.

pub mod inputs;
pub mod scenario;
mod scenario_proto;
mod scenario_wire;
pub mod stats;
pub mod tf_example;
pub mod tfrecord;
pub mod timing;

pub use inputs::expand_inputs;
pub use scenario::*;
pub use stats::{InspectReport, ScenarioSummary, TotalSummary};
pub use tfrecord::{FORMATS_READ, RecordError, TfRecordReader, TfRecordWriter};

/// The prost types of package `waymo.open_dataset`.
#[allow(clippy::all, missing_docs)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/waymo.open_dataset.rs"));
}

use std::path::{Path, PathBuf};

/// Everything that can go wrong reading WOMD data; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum WomdError {
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}")]
    Record { path: PathBuf, source: RecordError },
    #[error("{path}: record {index} (byte offset {offset}): {reason}")]
    Decode {
        path: PathBuf,
        index: u64,
        offset: u64,
        reason: String,
    },
    #[error("{0}: empty file (no records)")]
    Empty(PathBuf),
    #[error("{0}: no such file, directory or glob match")]
    Missing(PathBuf),
    #[error("bad glob pattern {pattern}: {reason}")]
    Pattern { pattern: String, reason: String },
}

/// Decodes one record of either WOMD format: a `Scenario` proto, else a tf.Example.
pub fn decode_record(payload: &[u8]) -> Result<Scenario, String> {
    let scenario_error = match Scenario::decode(payload) {
        Ok(scenario) => return Ok(scenario),
        Err(reason) => reason,
    };
    match tf_example::decode(payload) {
        Ok(Some(scenario)) => Ok(scenario),
        Ok(None) => Err(format!(
            "not a Scenario proto ({scenario_error}) nor a WOMD tf.Example; {FORMATS_READ}"
        )),
        Err(reason) => Err(format!("WOMD tf.Example: {reason}")),
    }
}

/// One scenario read from a file, with where it came from.
#[derive(Debug, Clone)]
pub struct ScenarioRecord {
    pub path: PathBuf,
    pub index: u64,
    pub offset: u64,
    pub scenario: Scenario,
}

/// Streams the scenarios of one TFRecord file, decoding each record with [`decode_record`]. A
/// file without any record is an error (an empty shard is always a mistake in WOMD data).
pub struct ScenarioReader {
    path: PathBuf,
    records: TfRecordReader<std::io::BufReader<std::fs::File>>,
    /// The current record's bytes; one buffer serves every record.
    payload: Vec<u8>,
    yielded: bool,
    /// Which records (by index) to decode; the others are read past (see [`Self::only`]).
    keep: Option<Box<dyn Fn(u64) -> bool + Send>>,
}

impl ScenarioReader {
    pub fn open(path: &Path) -> Result<Self, WomdError> {
        let file = std::fs::File::open(path).map_err(|source| WomdError::Io {
            path: path.to_owned(),
            source,
        })?;
        Ok(Self {
            path: path.to_owned(),
            records: TfRecordReader::new(std::io::BufReader::new(file)),
            payload: Vec::new(),
            yielded: false,
            keep: None,
        })
    }

    /// Decodes and yields only the records whose index `keep` accepts. Framing and CRC errors
    /// are still reported for every record, since they stop or corrupt the reading of all.
    pub fn only(mut self, keep: impl Fn(u64) -> bool + Send + 'static) -> Self {
        self.keep = Some(Box::new(keep));
        self
    }
}

impl Iterator for ScenarioReader {
    type Item = Result<ScenarioRecord, WomdError>;

    fn next(&mut self) -> Option<Self::Item> {
        let (index, offset) = loop {
            let (index, offset) = (self.records.index(), self.records.offset());
            let first = !std::mem::replace(&mut self.yielded, true);
            match self.records.read_into(&mut self.payload) {
                Ok(false) if first => return Some(Err(WomdError::Empty(self.path.clone()))),
                Ok(false) => return None,
                Ok(true) if self.keep.as_ref().is_some_and(|keep| !keep(index)) => {}
                Ok(true) => break (index, offset),
                Err(source) => {
                    return Some(Err(WomdError::Record {
                        path: self.path.clone(),
                        source,
                    }));
                }
            }
        };
        Some(
            decode_record(&self.payload)
                .map(|scenario| ScenarioRecord {
                    path: self.path.clone(),
                    index,
                    offset,
                    scenario,
                })
                .map_err(|reason| WomdError::Decode {
                    path: self.path.clone(),
                    index,
                    offset,
                    reason,
                }),
        )
    }
}

/// Streams every scenario of every input (files, directories or globs), in order. The stream is
/// `Send`, so that another thread (a Python iterator's caller) may go on with it.
pub fn read_scenarios(
    inputs: &[PathBuf],
) -> Result<impl Iterator<Item = Result<ScenarioRecord, WomdError>> + Send + use<>, WomdError> {
    read_selected_scenarios(inputs, |_, _| true)
}

/// [`read_scenarios`], decoding only the records `keep(file, record index)` accepts (see
/// [`ScenarioReader::only`]).
pub fn read_selected_scenarios<Keep: Fn(&Path, u64) -> bool + Send + Sync + 'static>(
    inputs: &[PathBuf],
    keep: Keep,
) -> Result<impl Iterator<Item = Result<ScenarioRecord, WomdError>> + Send + use<Keep>, WomdError> {
    let files = expand_inputs(inputs)?;
    let keep = std::sync::Arc::new(keep);
    Ok(files
        .into_iter()
        .flat_map(move |path| match ScenarioReader::open(&path) {
            Ok(reader) => {
                let keep = keep.clone();
                Box::new(reader.only(move |index| keep(&path, index)))
                    as Box<dyn Iterator<Item = _> + Send>
            }
            Err(e) => Box::new(std::iter::once(Err(e))),
        }))
}

/// Reads every input and counts what `recoat inspect` reports; stops at the first bad record.
pub fn inspect(inputs: &[PathBuf]) -> Result<InspectReport, WomdError> {
    let mut report = InspectReport::default();
    for path in expand_inputs(inputs)? {
        let mut file_total = TotalSummary::default();
        for record in ScenarioReader::open(&path)? {
            let summary = ScenarioSummary::of(&record?.scenario);
            file_total += &TotalSummary::from(&summary);
            report.scenarios.push(summary);
        }
        report.total += &file_total;
        report.files.push(stats::FileSummary {
            path: path.display().to_string(),
            total: file_total,
        });
    }
    Ok(report)
}
