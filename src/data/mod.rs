//! Data for the network: examples (sample + raster) built from scenarios, held in an in-memory
//! cache when they fit a byte budget or streamed on worker threads otherwise, shuffled per
//! epoch, and the batcher into Burn tensors. Knows nothing of the network's layers.

mod batch;
mod cache;
mod example;
mod pipeline;

pub use batch::{Batch, make_batch, make_input};
pub use cache::{EpochBatches, ExampleCache, Examples, TrainingData, example_bytes};
pub use example::{Example, build_examples};
pub use pipeline::{DataConfig, DataError, DataStats, EpochStream, scan_counts};
