//! Features built from the real WOMD scenarios in `../shared/data/womd/` (skipped when absent).

use recoat::features::*;
use recoat::womd::timing::STEPS_PER_POINT;
use recoat::womd::{AgentType, Scenario, ScenarioReader};
use std::path::Path;

const FILES: [&str; 3] = [
    "motion_data_one_scenario.tfrecord",
    "womd_scenario_input.tfrecord",
    "gpudrive_womd_5scenarios_lossy.tfrecord",
];

fn real_scenarios(file: &str) -> Vec<Scenario> {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/womd")).join(file);
    if !path.exists() {
        eprintln!("skipped: {} is absent", path.display());
        return Vec::new();
    }
    ScenarioReader::open(&path)
        .unwrap()
        .map(|r| r.unwrap().scenario)
        .collect()
}

#[test]
fn every_agent_to_predict_gets_a_consistent_sample() {
    for file in FILES {
        for scenario in real_scenarios(file) {
            let set = build_samples(&scenario, &SampleFilter::default());
            assert_eq!(
                set.samples.len() + set.skipped.total(),
                scenario.tracks_to_predict.len(),
                "{file}"
            );
            let index = SceneIndex::new(&scenario);
            let (mut vehicles, mut with_paths) = (0, 0);
            for s in &set.samples {
                assert_eq!(index.sample(s.track_index).as_ref(), Ok(s), "one code path");
                let now = s.history[HISTORY_STEPS - 1];
                assert!(s.history_mask[HISTORY_STEPS - 1]);
                assert!(
                    now[0].abs() < 1e-3 && now[1].abs() < 1e-3 && now[4].abs() < 1e-6,
                    "{now:?}"
                );
                assert!((now[2].hypot(now[3]) - s.current_speed).abs() < 1e-3);
                // Neighbours: valid slots first, nearest first, within the radius.
                let used = s.neighbor_mask.iter().filter(|&&m| m).count();
                assert!(s.neighbor_mask[..used].iter().all(|&m| m));
                let distances: Vec<f32> = (0..used)
                    .map(|i| {
                        s.neighbors[i][HISTORY_STEPS - 1][0]
                            .hypot(s.neighbors[i][HISTORY_STEPS - 1][1])
                    })
                    .collect();
                assert!(
                    distances.windows(2).all(|w| w[0] <= w[1] + 1e-4),
                    "{distances:?}"
                );
                assert!(
                    distances
                        .iter()
                        .all(|&d| d <= NEIGHBOR_RADIUS_M as f32 + 1e-3)
                );
                // Ground truth mapped back lands on the track.
                let track = &scenario.tracks[s.track_index];
                for (k, p) in s
                    .future
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| s.future_mask[*k])
                {
                    let step = scenario.current_time_index + (k + 1) * STEPS_PER_POINT;
                    let [x, y] = s.frame.to_global(*p);
                    assert!((x - track.states[step].x).hypot(y - track.states[step].y) < 1e-2);
                }
                if s.agent_type == AgentType::Vehicle {
                    vehicles += 1;
                    if s.path_mask[0] {
                        with_paths += 1;
                        // Starts at the vehicle's projection on a lane it can be on.
                        assert!(
                            s.paths[0][0][0].abs() < 3.5 && s.paths[0][0][1].abs() < 3.5,
                            "{:?}",
                            s.paths[0][0]
                        );
                    }
                } else {
                    assert!(s.path_mask.iter().all(|&m| !m));
                }
            }
            eprintln!(
                "{file} {}: {} samples, {}; {with_paths}/{vehicles} vehicles with centrelines",
                scenario.id,
                set.samples.len(),
                set.skipped
            );
        }
    }
}
