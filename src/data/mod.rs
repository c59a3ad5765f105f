//! Data for the network: examples (sample + raster) built on worker threads from streamed
//! scenarios, a seeded shuffle buffer, the batcher into Burn tensors, and the split of batches
//! across devices. Knows nothing of the network's layers.

mod batch;
pub mod feed;
mod pipeline;

pub use batch::{Batch, make_batch, make_input};
pub use feed::split_batch;
pub use pipeline::{
    DataConfig, DataError, DataStats, EpochStream, Example, build_examples, scan_counts,
};
