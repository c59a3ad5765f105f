//! The `render` command as a library function: one PNG per agent to predict, or one contact
//! sheet per scenario, rendered in parallel over scenarios and agents.

use super::draw::{Rasterizer, opaque};
use super::image::{GLYPH_PX, draw_text, save_pixmap_png};
use super::view::RASTER_SIZE;
use super::{RasterError, SceneGeometry, file_stem};
use crate::features::{AgentSample, SampleFilter, SceneIndex, SkipCounts};
use crate::womd::{ScenarioRecord, WomdError, read_scenarios};
use crate::worker::catch_panic;
use rayon::prelude::*;
use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};
use tiny_skia::{ColorU8, Pixmap, PixmapPaint, Transform};

/// What to render.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RenderOptions {
    /// Only this scenario id.
    pub scenario: Option<String>,
    /// Only this track id.
    pub agent: Option<i32>,
    /// Also one contact sheet per scenario (`<scenario_id>_sheet.png`) besides the PNG per agent
    /// (`<scenario_id>_<track_id>.png`).
    pub sheet: bool,
}

/// What was rendered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RenderSummary {
    /// Scenarios that matched the options.
    pub scenarios: usize,
    /// Agent rasters drawn (on their own or on sheets).
    pub images: usize,
    pub sheets: usize,
    /// Agents to predict that got no raster, by reason.
    pub skipped: SkipCounts,
    /// Scenarios whose map had more geometry than the raster keeps (some left out).
    pub capped_scenarios: usize,
}

impl RenderSummary {
    fn merged(mut self, other: RenderSummary) -> Self {
        self.scenarios += other.scenarios;
        self.images += other.images;
        self.sheets += other.sheets;
        self.skipped.merge(&other.skipped);
        self.capped_scenarios += other.capped_scenarios;
        self
    }
}

impl fmt::Display for RenderSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} scenarios, {} rasters", self.scenarios, self.images)?;
        if self.sheets > 0 {
            write!(f, " on {} contact sheets", self.sheets)?;
        }
        write!(f, "; agents to predict: {}", self.skipped)?;
        if self.capped_scenarios > 0 {
            write!(
                f,
                "\nwarning: {} scenarios have more map geometry than a raster keeps: some was left out",
                self.capped_scenarios
            )?;
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Read(#[from] WomdError),
    #[error("{}", path.display())]
    CreateDir {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: record {record}: scenario {scenario}, track {track_id}", file.display())]
    Agent {
        file: PathBuf,
        record: u64,
        scenario: String,
        track_id: i32,
        source: RasterError,
    },
    #[error("{}: record {record}: scenario {scenario}: contact sheet", file.display())]
    Sheet {
        file: PathBuf,
        record: u64,
        scenario: String,
        source: RasterError,
    },
    #[error("no agent to predict matches {0}")]
    NoMatch(String),
    #[error("{}: record {record}: scenario {scenario}: rendering failed: {message}", file.display())]
    Worker {
        file: PathBuf,
        record: u64,
        scenario: String,
        message: String,
    },
    #[error(
        "{}: record {record}: scenario {scenario:?} was already rendered from {}, record {first_record}: its files would overwrite those",
        file.display(), first_file.display()
    )]
    DuplicateScenario {
        file: PathBuf,
        record: u64,
        scenario: String,
        first_file: PathBuf,
        first_record: u64,
    },
}

/// Contact sheet layout: gap between tiles and label height (pixels).
const SHEET_GAP_PX: u32 = 4;
const LABEL_PX: u32 = 2 * GLYPH_PX + 4;
const LABEL_COLOR: ColorU8 = ColorU8::from_rgba(255, 255, 255, 255);
const SHEET_BACKGROUND: ColorU8 = ColorU8::from_rgba(40, 40, 40, 255);

thread_local! {
    static RASTERIZER: RefCell<Rasterizer> = RefCell::new(Rasterizer::new());
}

/// Renders every agent to predict of every scenario in `inputs` (files, directories, globs) that
/// matches the options into `out_dir`; agents that cannot be rendered (invalid current state,
/// NaN coordinates) are counted in the summary. Filters that match nothing are an error. The
/// progress bar, if any, advances by one per scenario read. Scenario ids become file names
/// through [`file_stem`] (never a path outside `out_dir`); a scenario id met twice is an error
/// rather than a silent overwrite.
pub fn render_files(
    inputs: &[PathBuf],
    out_dir: &Path,
    options: &RenderOptions,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<RenderSummary, RenderError> {
    std::fs::create_dir_all(out_dir).map_err(|source| RenderError::CreateDir {
        path: out_dir.to_owned(),
        source,
    })?;
    // The record stream is not Send: read a batch of scenarios, render it in parallel, repeat.
    let batch_size = 4 * rayon::current_num_threads();
    let mut records = read_scenarios(inputs)?;
    let mut summary = RenderSummary::default();
    let mut rendered_from: HashMap<String, (PathBuf, u64)> = HashMap::new();
    loop {
        let batch: Vec<ScenarioRecord> = records
            .by_ref()
            .take(batch_size)
            .collect::<Result<_, _>>()?;
        if batch.is_empty() {
            break;
        }
        let selected: Vec<&ScenarioRecord> = batch
            .iter()
            .filter(|record| {
                options
                    .scenario
                    .as_ref()
                    .is_none_or(|id| *id == record.scenario.id)
            })
            .collect();
        for record in &selected {
            let first = (record.path.clone(), record.index);
            if let Some((first_file, first_record)) =
                rendered_from.insert(record.scenario.id.clone(), first)
            {
                return Err(RenderError::DuplicateScenario {
                    file: record.path.clone(),
                    record: record.index,
                    scenario: record.scenario.id.clone(),
                    first_file,
                    first_record,
                });
            }
        }
        let rendered = selected
            .par_iter()
            .map(|record| {
                catch_panic(|| render_scenario(record, out_dir, options)).unwrap_or_else(
                    |message| {
                        Err(RenderError::Worker {
                            file: record.path.clone(),
                            record: record.index,
                            scenario: record.scenario.id.clone(),
                            message,
                        })
                    },
                )
            })
            .try_reduce(RenderSummary::default, |a, b| Ok(a.merged(b)))?;
        summary = summary.merged(rendered);
        if let Some(bar) = progress {
            bar.inc(batch.len() as u64);
        }
    }
    if summary.images == 0 && (options.scenario.is_some() || options.agent.is_some()) {
        let mut wanted = Vec::new();
        if let Some(id) = &options.scenario {
            wanted.push(format!("scenario {id}"));
        }
        if let Some(track) = options.agent {
            wanted.push(format!("track {track}"));
        }
        return Err(RenderError::NoMatch(wanted.join(", ")));
    }
    Ok(summary)
}

fn render_scenario(
    record: &ScenarioRecord,
    out_dir: &Path,
    options: &RenderOptions,
) -> Result<RenderSummary, RenderError> {
    let scenario = &record.scenario;
    let set = SceneIndex::new(scenario).samples(&SampleFilter {
        agent_type: None,
        track_id: options.agent,
    });
    let scene = SceneGeometry::new(scenario);
    let name = file_stem(&scenario.id);
    let agent_error = |sample: &AgentSample, source| RenderError::Agent {
        file: record.path.clone(),
        record: record.index,
        scenario: scenario.id.clone(),
        track_id: sample.track_id,
        source,
    };
    let mut summary = RenderSummary {
        scenarios: 1,
        images: set.samples.len(),
        sheets: 0,
        skipped: set.skipped,
        capped_scenarios: usize::from(scene.dropped_points > 0),
    };
    // Every agent gets its PNG; with `sheet`, its tile also goes on the scenario's sheet.
    let tiles = set
        .samples
        .par_iter()
        .map(|sample| {
            let path = out_dir.join(format!("{name}_{}.png", sample.track_id));
            let label = format!("{} {}", sample.track_id, sample.agent_type.name());
            RASTERIZER
                .with_borrow_mut(|r| {
                    r.draw(&scene, sample)?;
                    save_pixmap_png(r.pixmap(), &path)?;
                    Ok((label, options.sheet.then(|| r.pixmap().clone())))
                })
                .map_err(|e| agent_error(sample, e))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let tiles: Vec<(String, Pixmap)> = tiles
        .into_iter()
        .filter_map(|(label, tile)| tile.map(|t| (label, t)))
        .collect();
    if tiles.is_empty() {
        return Ok(summary);
    }
    let path = out_dir.join(format!("{name}_sheet.png"));
    contact_sheet(&tiles)
        .and_then(|sheet| save_pixmap_png(&sheet, &path))
        .map_err(|source| RenderError::Sheet {
            file: record.path.clone(),
            record: record.index,
            scenario: scenario.id.clone(),
            source,
        })?;
    summary.sheets = 1;
    Ok(summary)
}

/// Tiles in a near-square grid, each labelled underneath.
pub fn contact_sheet(tiles: &[(String, Pixmap)]) -> Result<Pixmap, RasterError> {
    let columns = (tiles.len() as f64).sqrt().ceil().max(1.0) as u32;
    let rows = (tiles.len() as u32).div_ceil(columns).max(1);
    let (cell_width, cell_height) = (
        RASTER_SIZE + SHEET_GAP_PX,
        RASTER_SIZE + LABEL_PX + SHEET_GAP_PX,
    );
    let (width, height) = (
        columns * cell_width + SHEET_GAP_PX,
        rows * cell_height + SHEET_GAP_PX,
    );
    let mut sheet = Pixmap::new(width, height).ok_or(RasterError::PixmapSize { width, height })?;
    sheet.fill(opaque(SHEET_BACKGROUND));
    for (i, (label, tile)) in tiles.iter().enumerate() {
        let x = SHEET_GAP_PX + (i as u32 % columns) * cell_width;
        let y = SHEET_GAP_PX + (i as u32 / columns) * cell_height;
        sheet.draw_pixmap(
            x as i32,
            y as i32,
            tile.as_ref(),
            &PixmapPaint::default(),
            Transform::identity(),
            None,
        );
        // Twice the font size when the label fits the tile with room to spare (a label as wide
        // as the tile would run into its neighbour's).
        let scale = if (label.chars().count() as u32) * 2 * GLYPH_PX < RASTER_SIZE {
            2
        } else {
            1
        };
        draw_text(
            &mut sheet,
            x as i32,
            (y + RASTER_SIZE + 2) as i32,
            label,
            scale,
            LABEL_COLOR,
        );
    }
    Ok(sheet)
}
