//! Agent features: the agent frame, target history, neighbours, candidate centrelines and ground
//! truth as plain arrays (no Burn, no pixels).

mod sample;

pub use sample::*;
