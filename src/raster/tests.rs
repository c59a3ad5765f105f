use super::*;
use crate::features::test_scenes::*;
use crate::features::{AgentSample, SampleFilter, build_sample, build_samples};
use crate::womd::timing::{CURRENT_STEP, TRACK_STEPS};
use crate::womd::{
    AgentType, LaneSignal, MapPoint, MapPolygon, RoadEdge, RoadEdgeType, RoadLine, RoadLineType,
    Scenario, SignalState, StopSign,
};
use tiny_skia::ColorU8;

fn rgb_of(c: ColorU8) -> [u8; 3] {
    [c.red(), c.green(), c.blue()]
}

fn pixel(rgb: &[u8], col: u32, row: u32) -> [u8; 3] {
    let i = ((row * RASTER_SIZE + col) * 3) as usize;
    [rgb[i], rgb[i + 1], rgb[i + 2]]
}

fn render_sample(scenario: &Scenario, sample: &AgentSample) -> Vec<u8> {
    let mut rgb = vec![0; RASTER_BYTES];
    Rasterizer::new()
        .render(&SceneGeometry::new(scenario), sample, &mut rgb)
        .unwrap();
    rgb
}

fn render(scenario: &Scenario) -> Vec<u8> {
    render_sample(scenario, &build_sample(scenario, 0).unwrap())
}

/// The pixel an agent-frame point falls in, for a target of this type.
fn pixel_of(agent_type: AgentType, local: [f64; 2]) -> (u32, u32) {
    let ppm = RASTER_SIZE as f64 / view_extent_m(agent_type);
    (
        (AGENT_PIXEL[0] + local[0] * ppm) as u32,
        (AGENT_PIXEL[1] - local[1] * ppm) as u32,
    )
}

const TYPES: [AgentType; 4] = [
    AgentType::Vehicle,
    AgentType::Cyclist,
    AgentType::Pedestrian,
    AgentType::Other,
];

#[test]
fn the_target_is_a_red_box_at_column_48_row_120_for_every_type() {
    for agent_type in TYPES {
        let mut target = moving_track(1, agent_type, [310.0, -42.0], 1.1, 3.0);
        for s in &mut target.states {
            (s.length, s.width) = (0.5, 0.5);
        }
        let lanes = vec![lane(1, &[[300.0, -60.0], [320.0, -20.0]], &[])];
        let rgb = render(&scenario(vec![target], lanes));
        assert_eq!(
            pixel(&rgb, 48, 120),
            rgb_of(palette::TARGET),
            "{agent_type:?}"
        );
    }
}

#[test]
fn neighbours_land_at_the_pixel_their_distance_and_the_scale_say() {
    let heading: f64 = -2.3;
    let (s, c) = heading.sin_cos();
    let at = |local: [f64; 2]| {
        [
            50.0 + c * local[0] - s * local[1],
            20.0 + s * local[0] + c * local[1],
        ]
    };
    for agent_type in [
        AgentType::Vehicle,
        AgentType::Cyclist,
        AgentType::Pedestrian,
    ] {
        let tracks = vec![
            moving_track(1, agent_type, at([0.0, 0.0]), heading, 0.0),
            moving_track(2, AgentType::Vehicle, at([10.0, 0.0]), heading, 0.0),
            // 10 m to the target's left must be above it: the image is not mirrored.
            moving_track(3, AgentType::Cyclist, at([0.0, 10.0]), heading + 1.0, 0.0),
            moving_track(4, AgentType::Pedestrian, at([-5.0, -8.0]), heading, 0.0),
        ];
        let rgb = render(&scenario(tracks, Vec::new()));
        for (local, color) in [
            ([10.0, 0.0], palette::VEHICLE),
            ([0.0, 10.0], palette::CYCLIST),
            ([-5.0, -8.0], palette::PEDESTRIAN),
        ] {
            let (col, row) = pixel_of(agent_type, local);
            assert_eq!(
                pixel(&rgb, col, row),
                rgb_of(color),
                "{agent_type:?} at {local:?} = ({col}, {row})"
            );
        }
        let (col, row) = pixel_of(agent_type, [0.0, 10.0]);
        assert!(row < 120 && col == 48);
    }
}

fn line(id: i64, line_type: RoadLineType, xy: &[[f64; 2]]) -> RoadLine {
    RoadLine {
        id,
        line_type,
        polyline: points(xy),
    }
}

fn square(id: i64, x: [f64; 2], y: [f64; 2]) -> MapPolygon {
    MapPolygon {
        id,
        polygon: points(&[[x[0], y[0]], [x[1], y[0]], [x[1], y[1]], [x[0], y[1]]]),
    }
}

/// A vehicle at the origin heading +x on lane 1 (y = 0), lane 2 at y = 8, lines, areas,
/// signals and a stop sign at known places.
fn street() -> Scenario {
    let lanes = vec![
        lane(1, &[[-50.0, 0.0], [100.0, 0.0]], &[]),
        lane(2, &[[-50.0, 8.0], [100.0, 8.0]], &[]),
    ];
    let mut sc = scenario(
        vec![moving_track(1, AgentType::Vehicle, [0.0, 0.0], 0.0, 5.0)],
        lanes,
    );
    let m = &mut sc.map;
    m.road_lines = vec![
        line(
            10,
            RoadLineType::SolidSingleWhite,
            &[[-50.0, -4.0], [100.0, -4.0]],
        ),
        line(
            11,
            RoadLineType::BrokenSingleWhite,
            &[[0.0, 4.0], [100.0, 4.0]],
        ),
        line(
            12,
            RoadLineType::SolidDoubleYellow,
            &[[-50.0, 12.0], [100.0, 12.0]],
        ),
    ];
    m.road_edges = vec![RoadEdge {
        id: 20,
        edge_type: RoadEdgeType::Boundary,
        polyline: points(&[[-50.0, -6.0], [100.0, -6.0]]),
    }];
    m.crosswalks = vec![square(30, [20.0, 24.0], [-3.0, 3.0])];
    m.speed_bumps = vec![square(31, [35.0, 33.0], [-2.0, 2.0])];
    m.stop_signs = vec![StopSign {
        id: 40,
        lanes: vec![1],
        position: MapPoint {
            x: 10.0,
            y: -8.0,
            z: 0.0,
        },
    }];
    let signal = |state, y| LaneSignal {
        lane: 1,
        state,
        stop_point: MapPoint { x: 40.0, y, z: 0.0 },
    };
    sc.signals = (0..TRACK_STEPS)
        .map(|_| {
            vec![
                signal(SignalState::Go, 0.0),
                signal(SignalState::Caution, 8.0),
            ]
        })
        .collect();
    sc.signals[CURRENT_STEP][0] = signal(SignalState::Stop, 0.0);
    sc
}

#[test]
fn map_features_are_drawn_where_their_geometry_says() {
    let rgb = render(&street());
    let at = |x: f64, y: f64| {
        let (col, row) = pixel_of(AgentType::Vehicle, [x, y]);
        pixel(&rgb, col, row)
    };
    let lane = rgb_of(palette::LANE);
    assert_eq!(at(30.0, 8.0), lane);
    assert_eq!(at(30.0, 9.5), lane);
    assert_eq!(at(30.0, 1.5), lane);
    assert_eq!(at(30.0, 10.5), [0, 0, 0], "beyond lane 2's half width");
    assert_eq!(at(30.0, -3.0), [0, 0, 0], "beyond lane 1's half width");
    assert_eq!(at(30.0, -4.0), rgb_of(palette::WHITE_LINE));
    assert_eq!(at(30.0, -6.0), rgb_of(palette::ROAD_EDGE));
    assert_eq!(at(30.0, 12.0), rgb_of(palette::YELLOW_LINE));
    // Broken: painted 0-3 m, 6-9 m, ... from its start.
    assert_eq!(at(1.5, 4.0), rgb_of(palette::WHITE_LINE));
    assert_eq!(at(4.5, 4.0), [0, 0, 0]);
    assert_eq!(at(7.5, 4.0), rgb_of(palette::WHITE_LINE));
    assert_eq!(at(22.0, 2.0), rgb_of(palette::CROSSWALK));
    assert_eq!(at(30.0, -1.5), lane);
    assert_eq!(
        at(34.0, 1.0),
        rgb_of(palette::SPEED_BUMP),
        "drawn whatever its winding"
    );
    // Signals show the current step's state.
    assert_eq!(at(40.0, 0.0), rgb_of(palette::LIGHT_RED));
    assert_eq!(at(40.0, 8.0), rgb_of(palette::LIGHT_YELLOW));
    assert_eq!(at(10.0, -8.0), rgb_of(palette::STOP_SIGN));
    // The vehicle's centreline runs along lane 1, over the markings but under the target.
    assert_eq!(at(50.0, 0.0), rgb_of(palette::CENTRELINE));
    assert_eq!(at(0.0, 0.0), rgb_of(palette::TARGET));
}

#[test]
fn lane_width_follows_the_spacing_of_neighbouring_lanes() {
    let mut sc = street();
    let neighbor = |feature_id| crate::womd::LaneNeighbor {
        feature_id,
        self_start_index: 0,
        self_end_index: 150,
        neighbor_start_index: 0,
        neighbor_end_index: 150,
    };
    sc.map.lanes[1].polyline.iter_mut().for_each(|p| p.y = 3.0);
    sc.map.lanes[0].left_neighbors = vec![neighbor(2)];
    sc.map.lanes[1].right_neighbors = vec![neighbor(1)];
    sc.map.road_lines.clear();
    let rgb = render(&sc);
    let (col, row) = pixel_of(AgentType::Vehicle, [30.0, -2.0]);
    assert_eq!(
        pixel(&rgb, col, row),
        [0, 0, 0],
        "3 m lanes end 1.5 m from their centre"
    );
    let (col, row) = pixel_of(AgentType::Vehicle, [30.0, -1.2]);
    assert_eq!(pixel(&rgb, col, row), rgb_of(palette::LANE));
}

/// Share of pixels differing by more than `tolerance` in some channel.
fn differing(a: &[u8], b: &[u8], tolerance: u8) -> f64 {
    let n = a
        .chunks(3)
        .zip(b.chunks(3))
        .filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > tolerance))
        .count();
    n as f64 / (RASTER_SIZE * RASTER_SIZE) as f64
}

fn assert_rasters_invariant(sc: &Scenario) {
    let before = build_samples(sc, &SampleFilter::default()).samples;
    let scene = SceneGeometry::new(sc);
    let mut r = Rasterizer::new();
    for (angle, shift) in [(0.7, [1234.5, -987.25]), (-2.9, [-3.0e3, 4.0e3])] {
        let moved_scenario = moved(sc, angle, shift);
        let moved_scene = SceneGeometry::new(&moved_scenario);
        let after = build_samples(&moved_scenario, &SampleFilter::default()).samples;
        for (a, b) in before.iter().zip(&after) {
            let (mut x, mut y) = (vec![0; RASTER_BYTES], vec![0; RASTER_BYTES]);
            r.render(&scene, a, &mut x).unwrap();
            r.render(&moved_scene, b, &mut y).unwrap();
            let share = differing(&x, &y, 48);
            assert!(
                share < 0.003,
                "track {}: {:.3}% of pixels differ",
                a.track_id,
                share * 100.0
            );
        }
    }
}

#[test]
fn rasters_do_not_change_when_the_scene_is_rotated_and_moved() {
    let sc = with_pedestrian_and_oncoming_vehicle(street(), [-12.0, 8.0]);
    assert_rasters_invariant(&sc);
    for file in [
        "motion_data_one_scenario.tfrecord",
        "womd_scenario_input.tfrecord",
    ] {
        if let Some(sc) = real_scenario(file) {
            assert_rasters_invariant(&sc);
        }
    }
}

#[test]
fn bad_geometry_is_left_out_and_bad_requests_are_errors() {
    // Empty map: black but for the target.
    let empty = scenario(
        vec![moving_track(1, AgentType::Vehicle, [5.0, 5.0], 0.3, 2.0)],
        Vec::new(),
    );
    let rgb = render(&empty);
    assert_eq!(pixel(&rgb, 48, 120), rgb_of(palette::TARGET));
    let lit = rgb.chunks(3).filter(|p| p != &[0, 0, 0]).count();
    assert!(lit < 200, "{lit} pixels lit");

    // One-point lanes, NaN points, degenerate polygons, NaN signals and agents.
    let mut sc = street();
    sc.map.lanes.push(lane(3, &[[5.0, 5.0]], &[1]));
    sc.map.lanes[1].polyline[20].y = f64::NAN;
    sc.map.lanes[1].polyline[10].x = 1e300;
    sc.map.road_lines[0].polyline[1].x = f64::INFINITY;
    sc.map.crosswalks.push(MapPolygon {
        id: 32,
        polygon: points(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]),
    });
    sc.map.speed_bumps.push(MapPolygon {
        id: 33,
        polygon: points(&[[f64::NAN, 0.0], [1.0, 1.0]]),
    });
    sc.map.stop_signs[0].position.x = f64::NAN;
    sc.signals[CURRENT_STEP][1].stop_point.y = f64::NAN;
    let mut huge = moving_track(6, AgentType::Vehicle, [-10.0, 8.0], 0.0, 1.0);
    huge.states[CURRENT_STEP].length = 1e30;
    sc.tracks.push(huge);
    let mut nan_agent = moving_track(5, AgentType::Vehicle, [3.0, 3.0], 0.0, 1.0);
    nan_agent.states[CURRENT_STEP].heading = f32::NAN;
    nan_agent.states[CURRENT_STEP - 2].x = f64::NAN;
    sc.tracks.push(nan_agent);
    sc.tracks[0].states[CURRENT_STEP - 1].y = f64::NAN;
    let rgb = render(&sc);
    assert_eq!(pixel(&rgb, 48, 120), rgb_of(palette::TARGET));
    let (col, row) = pixel_of(AgentType::Vehicle, [30.0, 8.0]);
    assert_eq!(pixel(&rgb, col, row), rgb_of(palette::LANE));
    let (col, row) = pixel_of(AgentType::Vehicle, [-10.0, 8.0]);
    assert_eq!(
        pixel(&rgb, col, row),
        rgb_of(palette::VEHICLE),
        "a garbage size gets the default"
    );
    let (col, row) = pixel_of(AgentType::Vehicle, [-6.0, 8.0]);
    assert_eq!(
        pixel(&rgb, col, row),
        rgb_of(palette::LANE),
        "not 1e30 m long"
    );

    let scene = SceneGeometry::new(&sc);
    let sample = build_sample(&sc, 0).unwrap();
    let mut r = Rasterizer::new();
    let mut short = vec![0; 100];
    assert!(matches!(
        r.render(&scene, &sample, &mut short),
        Err(RasterError::BufferSize { actual: 100, .. })
    ));
    let mut nan_frame = sample.clone();
    nan_frame.frame.x = f64::NAN;
    assert!(matches!(
        r.draw(&scene, &nan_frame),
        Err(RasterError::NonFiniteFrame)
    ));
    let mut other = sample.clone();
    other.scenario_id = "another".into();
    assert!(matches!(
        r.draw(&scene, &other),
        Err(RasterError::ScenarioMismatch { .. })
    ));
    let mut gone = sc.clone();
    gone.tracks[0].states[CURRENT_STEP].valid = false;
    assert!(matches!(
        r.draw(&SceneGeometry::new(&gone), &sample),
        Err(RasterError::TargetNotInScene(0))
    ));
}

#[test]
fn rgb_copy_png_and_view_agree() {
    let sc = street();
    let sample = build_sample(&sc, 0).unwrap();
    let mut r = Rasterizer::new();
    let mut rgb = vec![0; RASTER_BYTES];
    let view = r
        .render(&SceneGeometry::new(&sc), &sample, &mut rgb)
        .unwrap();
    let decoded = tiny_skia::Pixmap::decode_png(&to_png(&rgb).unwrap()).unwrap();
    assert_eq!(decoded.data(), r.pixmap().data());

    let [col, row] = view.world_to_pixel(10.0, 0.0);
    assert_eq!((col, row), (78.5, 120.5));
    let back = view.pixel_to_world([col, row]);
    assert!((back[0] - 10.0).abs() < 1e-9 && back[1].abs() < 1e-9);
    assert_eq!(view.local_to_pixel([0.0, 10.0]), [48.5, 90.5]);
}

#[test]
fn text_and_contact_sheets() {
    let mut pixmap = tiny_skia::Pixmap::new(40, 20).unwrap();
    draw_text(&mut pixmap, 1, 1, "1A", 2, palette::WHITE_LINE);
    let lit = pixmap.pixels().iter().filter(|p| p.red() == 255).count();
    assert!(lit > 40, "{lit}");
    let tile = tiny_skia::Pixmap::new(RASTER_SIZE, RASTER_SIZE).unwrap();
    let tiles: Vec<(String, tiny_skia::Pixmap)> = (0..3)
        .map(|i| (format!("{i} vehicle"), tile.clone()))
        .collect();
    let sheet = contact_sheet(&tiles).unwrap();
    assert_eq!(
        (sheet.width(), sheet.height()),
        (2 * 244 + 4, 2 * (244 + 20) + 4)
    );
}

#[test]
fn far_and_huge_geometry_is_clipped_and_capped() {
    let base = street();
    let mut sc = base.clone();
    // A broken line across 20,000 km through the view, and a road edge far out of any view.
    sc.map.road_lines.push(line(
        13,
        RoadLineType::BrokenSingleWhite,
        &[[-1e7, 2.0], [1e7, 2.0]],
    ));
    let far: Vec<[f64; 2]> = (0..1000).map(|i| [5e6 + i as f64, 0.0]).collect();
    sc.map.road_edges.push(RoadEdge {
        id: 21,
        edge_type: RoadEdgeType::Boundary,
        polyline: points(&far),
    });
    // One lane with more points than a feature may use.
    let crowded: Vec<[f64; 2]> = (0..geometry::MAX_FEATURE_POINTS + 500)
        .map(|i| [-40.0 + i as f64 * 1e-3, -20.0 + (i % 2) as f64])
        .collect();
    sc.map
        .lanes
        .push(lane(3, &[[-40.0, -20.0], [-39.0, -20.0]], &[]));
    sc.map.lanes[2].polyline = points(&crowded);

    let (before, after) = (SceneGeometry::new(&base), SceneGeometry::new(&sc));
    let region = after.region.unwrap();
    let width = region.max[0] - region.min[0];
    assert!(
        width < 200.0,
        "the region is around the one agent: {width} m"
    );
    let new_dashes = after.white_lines.len() - before.white_lines.len();
    assert!(
        new_dashes as f64 <= width / 6.0 + 2.0,
        "{new_dashes} dashes for a {width} m view"
    );
    assert_eq!(after.road_edges.len(), before.road_edges.len());
    assert_eq!(after.dropped_points, 500);
    // The dashes keep the pattern of the whole line: painted from -1e7 + 6k to + 3 metres.
    for dash in &after.white_lines[before.white_lines.len()..] {
        let phase = (dash.bounds.min[0] + 1e7).rem_euclid(6.0);
        let off_pattern = phase.min(6.0 - phase);
        assert!(
            off_pattern < 1e-6 || dash.bounds.min[0] <= region.min[0] + 1e-6,
            "{phase}"
        );
    }
    render(&sc);
}

#[test]
fn a_raster_draws_a_bounded_number_of_points() {
    // 300 crosswalks of 1,000 points each over the target: more than one raster may draw.
    let mut sc = street();
    let ring: Vec<[f64; 2]> = (0..1000)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 1000.0;
            [5.0 * a.cos(), 5.0 * a.sin()]
        })
        .collect();
    sc.map.crosswalks = (0..300)
        .map(|id| MapPolygon {
            id,
            polygon: points(&ring),
        })
        .collect();
    let scene = SceneGeometry::new(&sc);
    let drawn_points: usize = scene.crosswalks.iter().map(|c| c.points.len()).sum();
    assert!(drawn_points > draw::MAX_RASTER_POINTS);
    // Still drawn, the target on top.
    let mut rasterizer = Rasterizer::new();
    let mut rgb = vec![0; RASTER_BYTES];
    let sample = build_sample(&sc, 0).unwrap();
    rasterizer.render(&scene, &sample, &mut rgb).unwrap();
    assert!(rasterizer.points_drawn() <= draw::MAX_RASTER_POINTS);
    assert!(rasterizer.points_drawn() > draw::MAX_RASTER_POINTS - 1000);
    assert_eq!(pixel(&rgb, 48, 120), rgb_of(palette::TARGET));
}
