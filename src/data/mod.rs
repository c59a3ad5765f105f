//! Data for the network: examples (sample + raster) built on worker threads from streamed
//! scenarios, a seeded shuffle buffer, and the batcher into Burn tensors. Knows nothing of the
//! network's layers.

mod batch;
mod pipeline;

pub use batch::{Batch, make_batch, make_input};
pub use pipeline::{
    DataConfig, DataError, DataStats, EpochStream, Example, build_examples, scan_counts,
};
