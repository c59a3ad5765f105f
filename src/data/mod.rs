//! Data for the network: examples (sample + raster) built from scenarios by worker threads, held
//! in an in-memory cache when they fit a byte budget or streamed otherwise, shuffled per epoch,
//! the batcher into Burn tensors, and the split of batches across devices. Knows nothing of the
//! network's layers.

#[cfg(feature = "network")]
mod batch;
mod cache;
mod config;
mod example;
pub mod feed;
mod pipeline;

#[cfg(feature = "network")]
pub use batch::{
    Batch, IMAGENET_MEAN, IMAGENET_STD, InputArrays, input_arrays, make_batch, make_input,
};
pub use cache::{EpochBatches, ExampleCache, Examples, TrainingData, example_bytes};
pub use config::{DataConfig, DataError, DataStats};
pub use example::{Example, build_examples};
pub use feed::split_batch;
pub use pipeline::{EpochStream, scan_counts};
