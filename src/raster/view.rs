//! The raster's world-to-pixel transform, public so that other code can draw on a raster.

use crate::features::AgentFrame;
use crate::features::polyline::{Bounds, Point, distance};
use crate::womd::AgentType;

/// Width and height of a raster in pixels.
pub const RASTER_SIZE: u32 = 240;
/// Bytes of one RGB raster (row-major, height x width x 3).
pub const RASTER_BYTES: usize = (RASTER_SIZE * RASTER_SIZE * 3) as usize;
/// The target's position in pixel coordinates: the centre of pixel column 48, row 120, i.e.
/// (1/5, 1/2) of the image. Pixel (c, r) covers [c, c + 1) x [r, r + 1).
pub const AGENT_PIXEL: [f64; 2] = [48.5, 120.5];

/// Side of the square area a raster covers (metres), by target type.
pub fn view_extent_m(agent_type: AgentType) -> f64 {
    match agent_type {
        AgentType::Pedestrian => 40.0,
        AgentType::Cyclist => 60.0,
        AgentType::Vehicle | AgentType::Other | AgentType::Unset => 80.0,
    }
}

/// Farthest distance (metres) from an agent at which anything of its raster can show: the image
/// corner farthest from [`AGENT_PIXEL`] at the coarsest scale.
pub fn view_reach_m() -> f64 {
    let corner_px = (RASTER_SIZE as f64 - AGENT_PIXEL[0]).hypot(AGENT_PIXEL[1]);
    [
        AgentType::Vehicle,
        AgentType::Pedestrian,
        AgentType::Cyclist,
    ]
    .map(|t| corner_px * view_extent_m(t) / RASTER_SIZE as f64)
    .into_iter()
    .fold(0.0, f64::max)
}

/// Maps world and agent-frame points to pixels: the agent at [`AGENT_PIXEL`], its heading to
/// the right (+column), its left (+y of the agent frame) up (-row), so the picture is seen from
/// above, not mirrored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RasterView {
    frame: AgentFrame,
    pixels_per_metre: f64,
    cos: f64,
    sin: f64,
}

impl RasterView {
    pub fn new(frame: AgentFrame, agent_type: AgentType) -> Self {
        let (sin, cos) = frame.heading.sin_cos();
        Self {
            frame,
            pixels_per_metre: RASTER_SIZE as f64 / view_extent_m(agent_type),
            cos,
            sin,
        }
    }

    pub fn frame(&self) -> &AgentFrame {
        &self.frame
    }

    pub fn pixels_per_metre(&self) -> f64 {
        self.pixels_per_metre
    }

    /// An agent-frame point (metres) to pixel coordinates (column, row).
    pub fn local_to_pixel(&self, local: [f64; 2]) -> [f32; 2] {
        [
            (AGENT_PIXEL[0] + local[0] * self.pixels_per_metre) as f32,
            (AGENT_PIXEL[1] - local[1] * self.pixels_per_metre) as f32,
        ]
    }

    /// A world point to pixel coordinates (column, row).
    pub fn world_to_pixel(&self, x: f64, y: f64) -> [f32; 2] {
        let (dx, dy) = (x - self.frame.x, y - self.frame.y);
        self.local_to_pixel([
            self.cos * dx + self.sin * dy,
            -self.sin * dx + self.cos * dy,
        ])
    }

    /// Pixel coordinates back to the agent frame (metres).
    pub fn pixel_to_local(&self, pixel: [f32; 2]) -> [f64; 2] {
        [
            (pixel[0] as f64 - AGENT_PIXEL[0]) / self.pixels_per_metre,
            (AGENT_PIXEL[1] - pixel[1] as f64) / self.pixels_per_metre,
        ]
    }

    /// Pixel coordinates back to the world.
    pub fn pixel_to_world(&self, pixel: [f32; 2]) -> Point {
        let [lx, ly] = self.pixel_to_local(pixel);
        [
            self.frame.x + self.cos * lx - self.sin * ly,
            self.frame.y + self.sin * lx + self.cos * ly,
        ]
    }

    /// Whether anything within `bounds` (world) can show on the raster, strokes up to
    /// `margin_px` wide included. Tests the box's enclosing circle against the image, so that a
    /// rotated view culls as tightly as an aligned one.
    pub fn may_show(&self, bounds: &Bounds, margin_px: f64) -> bool {
        let centre = [
            (bounds.min[0] + bounds.max[0]) / 2.0,
            (bounds.min[1] + bounds.max[1]) / 2.0,
        ];
        let reach = distance(bounds.min, bounds.max) / 2.0 * self.pixels_per_metre + margin_px;
        let [col, row] = self.world_to_pixel(centre[0], centre[1]).map(f64::from);
        let size = RASTER_SIZE as f64;
        col + reach >= 0.0 && col - reach <= size && row + reach >= 0.0 && row - reach <= size
    }
}
