//! The `animate` command: one animation per scenario, a frame per step at 10 Hz, one panel per
//! prediction file side by side (one panel without predictions).

use super::VizError;
use super::encode::{Format, Palette, encode};
use super::inputs::{Group, Method, load_inputs};
use super::scene::{Panel, Scene, WorldView, palette};
use crate::raster::file_stem;
use crate::womd::Scenario;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use tiny_skia::Pixmap;

/// A frame lasts this many hundredths of a second: the data's 10 Hz.
const DELAY_CS: u16 = 10;

#[derive(Debug, Clone)]
pub struct AnimateOptions {
    /// Only this scenario (default: every scenario of the inputs).
    pub scenario: Option<String>,
    /// Prediction files, one panel each.
    pub predictions: Vec<PathBuf>,
    pub format: Format,
    /// Each panel's width and height in pixels.
    pub size: u32,
}

#[derive(Debug, Default)]
pub struct AnimateSummary {
    pub written: Vec<PathBuf>,
    pub frames: usize,
}

impl std::fmt::Display for AnimateSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for path in &self.written {
            writeln!(f, "{}", path.display())?;
        }
        write!(
            f,
            "{} animations, {} frames",
            self.written.len(),
            self.frames
        )
    }
}

/// The frames of one scenario's animation, drawn one step at a time into a reused pixmap.
pub struct Animation<'a> {
    scene: Scene<'a>,
    titles: Vec<String>,
    groups: Vec<&'a [Group]>,
    backgrounds: Vec<Pixmap>,
    panel: Pixmap,
    frame: Pixmap,
}

impl<'a> Animation<'a> {
    /// The animation of `scenario` with a `size`-pixel square panel per method (one without).
    pub fn new(scenario: &'a Scenario, methods: &'a [Method], size: u32) -> Result<Self, VizError> {
        let groups: Vec<&'a [Group]> = if methods.is_empty() {
            vec![&[]]
        } else {
            methods.iter().map(|m| m.groups(&scenario.id)).collect()
        };
        let titles = if methods.is_empty() {
            vec![format!("scenario {}", scenario.id)]
        } else {
            methods
                .iter()
                .map(|m| format!("{}  |  scenario {}", m.name, scenario.id))
                .collect()
        };
        let all: Vec<&Group> = groups.iter().flat_map(|g| g.iter()).collect();
        let scene = Scene::new(scenario, size, size, &all)?;
        let too_big = VizError::FrameSize {
            width: size * groups.len() as u32,
            height: size,
        };
        let panel = Pixmap::new(size, size).ok_or(VizError::FrameSize {
            width: size,
            height: size,
        })?;
        let frame = Pixmap::new(size * groups.len() as u32, size).ok_or(too_big)?;
        let backgrounds = titles
            .iter()
            .zip(&groups)
            .map(|(title, groups)| scene.background(&Panel { title, groups }))
            .collect();
        Ok(Self {
            scene,
            titles,
            groups,
            backgrounds,
            panel,
            frame,
        })
    }

    pub fn num_frames(&self) -> usize {
        self.scene.num_steps()
    }

    /// Each panel's world-to-pixel map (panel `k` starts `k * size` pixels to the right).
    pub fn view(&self) -> WorldView {
        self.scene.view()
    }

    pub fn width(&self) -> u32 {
        self.frame.width()
    }

    pub fn height(&self) -> u32 {
        self.frame.height()
    }

    /// Draws the frame of `step`.
    pub fn draw(&mut self, step: usize) -> &Pixmap {
        let size = self.panel.width() as usize;
        let stride = self.frame.width() as usize * 4;
        let panels = self.titles.iter().zip(&self.groups).zip(&self.backgrounds);
        for (k, ((title, groups), background)) in panels.enumerate() {
            let panel = Panel { title, groups };
            self.scene.draw(step, &panel, background, &mut self.panel);
            let frame = self.frame.data_mut();
            for (y, row) in self.panel.data().chunks_exact(size * 4).enumerate() {
                let start = y * stride + k * size * 4;
                frame[start..start + size * 4].copy_from_slice(row);
            }
        }
        &self.frame
    }
}

/// One scenario's animation as GIF or APNG bytes.
pub fn animate_scenario(
    scenario: &Scenario,
    methods: &[Method],
    size: u32,
    format: Format,
) -> Result<Vec<u8>, VizError> {
    let mut animation = Animation::new(scenario, methods, size)?;
    let frames = animation.num_frames();
    // The palette learns from the first, the current and the last frame.
    let samples: Vec<Pixmap> = [0, scenario.current_time_index, frames.saturating_sub(1)]
        .into_iter()
        .map(|step| animation.draw(step.min(frames.saturating_sub(1))).clone())
        .collect();
    let sample_refs: Vec<&Pixmap> = samples.iter().collect();
    let palette = Palette::new(&palette::ALL, &sample_refs);
    let (width, height) = (animation.width(), animation.height());
    encode(
        format,
        width,
        height,
        frames,
        DELAY_CS,
        &palette,
        |step, out| palette.index(animation.draw(step), out),
    )
}

/// Writes `<out_dir>/<scenario>.gif` (or `.png`) for every scenario selected, in parallel; the
/// scenario id is encoded by [`file_stem`] so that no id writes outside `out_dir`.
pub fn animate_files(
    inputs: &[PathBuf],
    out_dir: &Path,
    options: &AnimateOptions,
) -> Result<AnimateSummary, VizError> {
    let (scenarios, methods) =
        load_inputs(inputs, options.scenario.as_deref(), &options.predictions)?;
    std::fs::create_dir_all(out_dir).map_err(|source| VizError::Io {
        path: out_dir.to_owned(),
        source,
    })?;
    let written = scenarios
        .par_iter()
        .map(|scenario| {
            let bytes = animate_scenario(scenario, &methods, options.size, options.format)?;
            let name = format!("{}.{}", file_stem(&scenario.id), options.format.extension());
            let path = out_dir.join(name);
            crate::files::write_atomically(&path, &bytes).map_err(|source| VizError::Io {
                path: path.clone(),
                source,
            })?;
            Ok((path, scenario.num_steps()))
        })
        .collect::<Result<Vec<_>, VizError>>()?;
    Ok(AnimateSummary {
        frames: written.iter().map(|(_, n)| n).sum(),
        written: written.into_iter().map(|(p, _)| p).collect(),
    })
}
