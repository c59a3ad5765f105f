//! What the feed, the streaming pipeline and the cache share: the data settings of a run, the
//! errors of reading and building examples, and what one pass over the data met.

use crate::womd::{AgentType, WomdError};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DataConfig {
    pub inputs: Vec<PathBuf>,
    pub agent_type: AgentType,
    pub batch_size: usize,
    /// Examples held for shuffling when streaming; 0 or 1 keeps file order.
    pub shuffle_buffer: usize,
    /// Scenarios each worker prepares ahead of the batches.
    pub chunk_scenarios: usize,
    /// Worker threads reading, decoding and building examples (0: one per core); see
    /// [`super::feed`].
    pub workers: usize,
    /// Batches prepared ahead of the model when streaming.
    pub prefetch_batches: usize,
    /// Stop at the first corrupt record instead of counting and skipping it.
    pub strict: bool,
    /// Drop a last incomplete batch (training) or keep it (validation, prediction).
    pub drop_last: bool,
    /// The average-pooling factor of the rasters the model reads, or `None` for a model
    /// without the image encoder (no rasters are drawn).
    pub image_pool: Option<usize>,
    /// The examples are built once and kept in memory when they take at most this many bytes.
    pub cache_budget_bytes: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error(transparent)]
    Womd(#[from] WomdError),
    #[error("no {agent_type} agents to predict in {inputs}")]
    Empty {
        agent_type: &'static str,
        inputs: String,
    },
    #[error("{stage} failed on {location}: {message}")]
    Worker {
        stage: &'static str,
        location: String,
        message: String,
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
