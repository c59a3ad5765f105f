//! The bird's-eye-view raster of the paper (section III-B): 240x240 RGB, centred on the target
//! agent and rotated so that its heading points right, drawn with tiny-skia (anti-aliased).
//!
//! - [`SceneGeometry`]: what is prepared once per scenario (simplified, culled pieces);
//! - [`Rasterizer`]: one per thread, draws an [`AgentSample`](crate::features::AgentSample)'s
//!   raster into its reused Pixmap and copies it out as RGB;
//! - [`RasterView`]: the world-to-pixel transform, for drawing on top (predictions, text);
//! - [`render_files`]: the `render` command (PNGs and contact sheets).

mod draw;
pub mod file_name;
mod geometry;
mod image;
mod render;
#[cfg(test)]
mod tests;
mod view;

pub use draw::{Rasterizer, agent_color, blank, palette};
pub use file_name::file_stem;
pub use geometry::{AgentShape, BIKE_LANE_WIDTH_M, DEFAULT_LANE_WIDTH_M, SceneGeometry, Shape};
pub use image::{
    GLYPH_PX, copy_rgb, draw_text, encode_png, opaque_pixmap, rgb_to_pixmap, save_pixmap_png,
    save_png, to_png,
};
pub use render::{RenderError, RenderOptions, RenderSummary, contact_sheet, render_files};
pub use view::{AGENT_PIXEL, RASTER_BYTES, RASTER_SIZE, RasterView, view_extent_m};

use std::path::PathBuf;

/// What can go wrong drawing or saving a raster.
#[derive(Debug, thiserror::Error)]
pub enum RasterError {
    #[error("the RGB buffer holds {actual} bytes, a raster needs {expected}")]
    BufferSize { expected: usize, actual: usize },
    #[error("a {width}x{height} pixmap cannot be made or used here")]
    PixmapSize { width: u32, height: u32 },
    #[error(
        "a sample of scenario {sample:?} cannot be drawn on the geometry of scenario {scene:?}"
    )]
    ScenarioMismatch { sample: String, scene: String },
    #[error("track index {0} is not an agent valid at the current step")]
    TargetNotInScene(usize),
    #[error("the agent frame is not finite (or absurdly far)")]
    NonFiniteFrame,
    #[error("PNG encoding: {0}")]
    Png(String),
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}
