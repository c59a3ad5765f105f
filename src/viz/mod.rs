//! Pictures, animations, the HTML viewer and charts: a scenario drawn in its own (world) frame.
//!
//! - [`scene`]: one step of a scenario drawn into a pixmap (map, agents, signals, predictions,
//!   clock, scale bar, legend);
//! - [`animate`]: the `animate` command, one GIF or APNG per scenario ([`encode`] writes them);
//! - [`view`]: the `view --html` command, one self-contained page with a canvas player;
//! - [`inputs`]: the scenarios and prediction files both read, checked against each other;
//! - [`report`]: the demo's Markdown report as an HTML page;
//! - [`chart`]: line charts with plotters (the demo's training curves and mAP);
//! - [`text`]: anti-aliased text in the embedded DejaVu Sans.

pub mod animate;
pub mod chart;
pub mod encode;
pub mod inputs;
pub mod report;
pub mod scene;
pub mod text;
pub mod view;

pub use animate::{AnimateOptions, AnimateSummary, animate_files, animate_scenario};
pub use encode::Format;
pub use inputs::{Group, Method, Mode, load_inputs, load_method};
pub use scene::{Scene, WorldView};
pub use view::{ViewOptions, write_view};

use std::path::PathBuf;

/// What can go wrong reading, drawing or writing a picture, an animation or a page.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error(transparent)]
    Womd(#[from] crate::womd::WomdError),
    #[error(transparent)]
    Predictions(#[from] crate::predict::records::PredictionError),
    #[error("no scenario {0:?} in the inputs")]
    UnknownScenario(String),
    #[error("the inputs hold no scenario")]
    NoScenarios,
    #[error(
        "{}: predictions for scenario {scenario:?}, which is not in the inputs (predictions for another scenario set?)",
        path.display()
    )]
    ForeignPredictions { path: PathBuf, scenario: String },
    #[error("{}: scenario {scenario:?} has no track {track} to match its prediction", path.display())]
    UnknownTrack {
        path: PathBuf,
        scenario: String,
        track: i32,
    },
    #[error("a {width}x{height} frame cannot be drawn")]
    FrameSize { width: u32, height: u32 },
    #[error("drawing a chart: {0}")]
    Chart(String),
    #[error("encoding the animation: {0}")]
    Encode(String),
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}
