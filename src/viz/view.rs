//! The `view --html` command: one self-contained page (the scenarios, predictions and player
//! inline, nothing fetched) with a canvas player: play and pause, step, scrub, speed, zoom and
//! pan, toggles for methods and modes, and the id, type and mode probabilities of the agent
//! under the pointer. The page is `view.html`; the data replaces its `__RECOAT_DATA__`.

use super::VizError;
use super::inputs::{Group, Method, load_inputs};
use super::scene::{WorldView, agent_color, palette};
use crate::womd::timing::STEP_SECONDS;
use crate::womd::{LaneType, MapPoint, MapPolygon, RoadMap, Scenario, SignalColor};
use serde::Serialize;
use std::path::{Path, PathBuf};
use tiny_skia::ColorU8;

const TEMPLATE: &str = include_str!("view.html");
const PLACEHOLDER: &str = "__RECOAT_DATA__";

#[derive(Debug, Clone, Default)]
pub struct ViewOptions {
    /// Only this scenario (default: every scenario of the inputs).
    pub scenario: Option<String>,
    /// Prediction files, each a method the page can show or hide.
    pub predictions: Vec<PathBuf>,
}

#[derive(Serialize)]
struct Page {
    methods: Vec<String>,
    colors: Colors,
    scenarios: Vec<SceneData>,
}

#[derive(Serialize)]
struct Colors {
    background: String,
    road: String,
    centreline: String,
    white_line: String,
    yellow_line: String,
    edge: String,
    crosswalk: String,
    speed_bump: String,
    stop_sign: String,
    /// Unknown, red, yellow, green.
    lights: [String; 4],
    vehicle: String,
    pedestrian: String,
    cyclist: String,
    other: String,
    truth: String,
    modes: Vec<String>,
}

fn css(c: ColorU8) -> String {
    format!("#{:02x}{:02x}{:02x}", c.red(), c.green(), c.blue())
}

impl Colors {
    fn new() -> Self {
        use crate::womd::AgentType::*;
        Self {
            background: css(palette::BACKGROUND),
            road: css(palette::ROAD),
            centreline: css(palette::CENTRELINE),
            white_line: css(palette::WHITE_LINE),
            yellow_line: css(palette::YELLOW_LINE),
            edge: css(palette::ROAD_EDGE),
            crosswalk: css(palette::CROSSWALK),
            speed_bump: css(palette::SPEED_BUMP),
            stop_sign: css(palette::STOP_SIGN),
            lights: [
                css(palette::LIGHT_UNKNOWN),
                css(palette::LIGHT_RED),
                css(palette::LIGHT_YELLOW),
                css(palette::LIGHT_GREEN),
            ],
            vehicle: css(agent_color(Vehicle)),
            pedestrian: css(agent_color(Pedestrian)),
            cyclist: css(agent_color(Cyclist)),
            other: css(agent_color(Other)),
            truth: css(palette::TRUTH),
            modes: palette::MODES.iter().map(|&c| css(c)).collect(),
        }
    }
}

/// Coordinates are written relative to the scene's origin, to the centimetre.
#[derive(Serialize)]
struct SceneData {
    id: String,
    origin: [f64; 2],
    /// x0, y0, x1, y1 of the crop (relative).
    bounds: [f64; 4],
    steps: usize,
    current: usize,
    times: Vec<f64>,
    map: MapData,
    tracks: Vec<TrackData>,
    /// Per step: x, y and colour (0 unknown, 1 red, 2 yellow, 3 green) of each lane's signal.
    signals: Vec<Vec<[f64; 3]>>,
    /// Per method, its groups for this scenario.
    predictions: Vec<Vec<GroupData>>,
}

#[derive(Serialize)]
struct MapData {
    /// Lanes: flat x, y lists; `bike` lanes are narrower.
    lanes: Vec<LaneData>,
    lines: Vec<LineData>,
    edges: Vec<Vec<f64>>,
    crosswalks: Vec<Vec<f64>>,
    speed_bumps: Vec<Vec<f64>>,
    driveways: Vec<Vec<f64>>,
    stop_signs: Vec<[f64; 2]>,
}

#[derive(Serialize)]
struct LaneData {
    bike: bool,
    p: Vec<f64>,
}

#[derive(Serialize)]
struct LineData {
    yellow: bool,
    broken: bool,
    p: Vec<f64>,
}

#[derive(Serialize)]
struct TrackData {
    id: i32,
    #[serde(rename = "type")]
    agent_type: &'static str,
    predict: bool,
    sdc: bool,
    /// Per step: x, y, heading, length, width, or null where invalid.
    s: Vec<Option<[f64; 5]>>,
}

#[derive(Serialize)]
struct GroupData {
    joint: bool,
    tracks: Vec<i32>,
    modes: Vec<ModeData>,
}

#[derive(Serialize)]
struct ModeData {
    p: f64,
    /// One flat x, y list per track of the group, at 2 Hz from 0.5 s after the current step.
    paths: Vec<Vec<f64>>,
}

fn cm(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// Positions relative to a scene's origin, to the centimetre.
struct Frame {
    origin: [f64; 2],
}

impl Frame {
    fn rel(&self, x: f64, y: f64) -> [f64; 2] {
        [cm(x - self.origin[0]), cm(y - self.origin[1])]
    }

    /// A flat x, y list.
    fn flat(&self, points: &[MapPoint]) -> Vec<f64> {
        points.iter().flat_map(|p| self.rel(p.x, p.y)).collect()
    }

    /// A flat x, y list of predicted points.
    fn flat32(&self, points: &[[f32; 2]]) -> Vec<f64> {
        points
            .iter()
            .flat_map(|p| self.rel(p[0] as f64, p[1] as f64))
            .collect()
    }

    fn polygons(&self, features: &[MapPolygon]) -> Vec<Vec<f64>> {
        features.iter().map(|f| self.flat(&f.polygon)).collect()
    }
}

impl SceneData {
    fn new(scenario: &Scenario, methods: &[Method]) -> Self {
        let groups: Vec<&[Group]> = methods.iter().map(|m| m.groups(&scenario.id)).collect();
        let fit =
            WorldView::of_scenario(scenario, groups.iter().flat_map(|g| g.iter()), 1000, 1000);
        let extent = 1000.0 / fit.scale;
        let frame = Frame {
            origin: [
                (fit.x0 + extent / 2.0).round(),
                (fit.y0 + extent / 2.0).round(),
            ],
        };
        let [bx0, by0] = frame.rel(fit.x0, fit.y0);
        Self {
            id: scenario.id.clone(),
            origin: frame.origin,
            bounds: [bx0, by0, cm(bx0 + extent), cm(by0 + extent)],
            steps: scenario.num_steps(),
            current: scenario.current_time_index,
            times: (0..scenario.num_steps())
                .map(|i| {
                    cm(scenario
                        .timestamps
                        .get(i)
                        .copied()
                        .unwrap_or(i as f64 * STEP_SECONDS))
                })
                .collect(),
            map: MapData::new(&scenario.map, &frame),
            tracks: TrackData::of_scenario(scenario, &frame),
            signals: signals(scenario, &frame),
            predictions: groups
                .iter()
                .map(|gs| gs.iter().map(|g| GroupData::new(g, &frame)).collect())
                .collect(),
        }
    }
}

impl MapData {
    fn new(map: &RoadMap, frame: &Frame) -> Self {
        Self {
            lanes: map
                .lanes
                .iter()
                .map(|l| LaneData {
                    bike: l.lane_type == LaneType::BikeLane,
                    p: frame.flat(&l.polyline),
                })
                .collect(),
            lines: map
                .road_lines
                .iter()
                .map(|l| LineData {
                    yellow: l.line_type.is_yellow(),
                    broken: l.line_type.is_broken(),
                    p: frame.flat(&l.polyline),
                })
                .collect(),
            edges: map
                .road_edges
                .iter()
                .map(|e| frame.flat(&e.polyline))
                .collect(),
            crosswalks: frame.polygons(&map.crosswalks),
            speed_bumps: frame.polygons(&map.speed_bumps),
            driveways: frame.polygons(&map.driveways),
            stop_signs: map
                .stop_signs
                .iter()
                .map(|s| frame.rel(s.position.x, s.position.y))
                .collect(),
        }
    }
}

impl TrackData {
    fn of_scenario(scenario: &Scenario, frame: &Frame) -> Vec<Self> {
        let predict: Vec<i32> = scenario.predicted_tracks().map(|(_, t)| t.id).collect();
        scenario
            .tracks
            .iter()
            .enumerate()
            .map(|(i, t)| Self {
                id: t.id,
                agent_type: t.agent_type.name(),
                predict: predict.contains(&t.id),
                sdc: i == scenario.sdc_track_index,
                s: t.states
                    .iter()
                    .map(|s| {
                        (s.valid && s.is_finite()).then(|| {
                            let [x, y] = frame.rel(s.x, s.y);
                            let r = |v: f32| cm(v as f64);
                            [x, y, r(s.heading), r(s.length), r(s.width)]
                        })
                    })
                    .collect(),
            })
            .collect()
    }
}

/// Per step, each lane signal's stop point and colour code.
fn signals(scenario: &Scenario, frame: &Frame) -> Vec<Vec<[f64; 3]>> {
    scenario
        .signals
        .iter()
        .map(|step| {
            step.iter()
                .map(|l| {
                    let [x, y] = frame.rel(l.stop_point.x, l.stop_point.y);
                    let c = match l.state.color() {
                        SignalColor::Unknown => 0.0,
                        SignalColor::Red => 1.0,
                        SignalColor::Yellow => 2.0,
                        SignalColor::Green => 3.0,
                    };
                    [x, y, c]
                })
                .collect()
        })
        .collect()
}

impl GroupData {
    fn new(group: &Group, frame: &Frame) -> Self {
        Self {
            joint: group.joint,
            tracks: group.track_ids(),
            modes: group
                .modes
                .iter()
                .map(|m| ModeData {
                    p: (m.probability as f64 * 1e4).round() / 1e4,
                    paths: m.paths.iter().map(|(_, p)| frame.flat32(p)).collect(),
                })
                .collect(),
        }
    }
}

/// The page of `scenarios` with the predictions of `methods`.
pub fn page(scenarios: &[Scenario], methods: &[Method]) -> String {
    let data = Page {
        methods: methods.iter().map(|m| m.name.clone()).collect(),
        colors: Colors::new(),
        scenarios: scenarios
            .iter()
            .map(|s| SceneData::new(s, methods))
            .collect(),
    };
    let json = serde_json::to_string(&data).expect("the page data serialises");
    // Inside <script>, "</" could close the element: JSON lets it be written "<\/".
    TEMPLATE.replacen(PLACEHOLDER, &json.replace("</", "<\\/"), 1)
}

/// Writes the page of the selected scenarios of `inputs` to `out`; the number of scenarios.
pub fn write_view(
    inputs: &[PathBuf],
    out: &Path,
    options: &ViewOptions,
) -> Result<usize, VizError> {
    let (scenarios, methods) =
        load_inputs(inputs, options.scenario.as_deref(), &options.predictions)?;
    let html = page(&scenarios, &methods);
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| VizError::Io {
            path: dir.to_owned(),
            source,
        })?;
    }
    crate::files::write_atomically(out, html.as_bytes()).map_err(|source| VizError::Io {
        path: out.to_owned(),
        source,
    })?;
    Ok(scenarios.len())
}
