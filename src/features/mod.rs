//! Agent features: the agent frame, target history, neighbours, candidate centrelines and ground
//! truth as plain arrays (no Burn, no pixels). One code path builds them for training and for
//! prediction; [`SceneIndex`] holds what is shared by all the samples of one scenario.

mod build;
pub mod lanes;
pub mod polyline;
mod sample;
#[cfg(test)]
pub(crate) mod test_scenes;
#[cfg(test)]
mod tests;

pub use build::*;
pub use sample::*;
