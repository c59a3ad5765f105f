//! The synthesiser checked from the outside, on a sample of scenarios: WOMD's conventions,
//! deterministic generation with unique ids, proto round trips, and invalid states as in real
//! data.

use crate::common::synth_sample::{SAMPLE, SEED, sample};
use recoat::synth::generate_scenario;
use recoat::womd::timing::CURRENT_STEP;
use recoat::womd::{AgentType, ObjectState, Scenario};
use std::collections::HashSet;

#[test]
fn every_scenario_follows_womd_conventions() {
    let mut ids = HashSet::new();
    for s in sample() {
        assert!(
            s.id.len() == 16
                && s.id
                    .chars()
                    .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase()),
            "{}",
            s.id
        );
        assert!(ids.insert(s.id.clone()), "duplicate id {}", s.id);
        assert_eq!(s.timestamps.len(), 91);
        for (i, t) in s.timestamps.iter().enumerate() {
            assert!((t - i as f64 * 0.1).abs() < 1e-9);
        }
        assert_eq!(s.current_time_index, CURRENT_STEP);
        assert!(
            (20..=80).contains(&s.tracks.len()),
            "{}: {} tracks",
            s.id,
            s.tracks.len()
        );
        assert!(s.tracks.iter().all(|t| t.states.len() == 91));
        let track_ids: HashSet<i32> = s.tracks.iter().map(|t| t.id).collect();
        assert_eq!(
            track_ids.len(),
            s.tracks.len(),
            "{}: track ids repeat",
            s.id
        );
        let sdc = &s.tracks[s.sdc_track_index];
        assert_eq!(sdc.agent_type, AgentType::Vehicle);
        assert!(
            sdc.states.iter().all(|st| st.valid),
            "{}: SDC not fully valid",
            s.id
        );

        assert!((1..=8).contains(&s.tracks_to_predict.len()), "{}", s.id);
        let predicted: HashSet<usize> = s.tracks_to_predict.iter().map(|r| r.track_index).collect();
        assert_eq!(predicted.len(), s.tracks_to_predict.len());
        assert!(
            s.tracks_to_predict
                .iter()
                .any(|r| s.tracks[r.track_index].agent_type == AgentType::Vehicle)
        );
        for r in &s.tracks_to_predict {
            let track = &s.tracks[r.track_index];
            assert!(
                track.states[CURRENT_STEP].valid,
                "{}: predicted track {} invalid now",
                s.id, track.id
            );
            let future_valid = track.states[CURRENT_STEP + 1..]
                .iter()
                .filter(|st| st.valid)
                .count();
            assert!(
                future_valid >= 72,
                "{}: predicted track {} valid at {future_valid}/80",
                s.id,
                track.id
            );
            assert!(matches!(r.difficulty, 1 | 2));
        }
        assert!(
            !s.objects_of_interest.is_empty()
                && s.objects_of_interest
                    .iter()
                    .all(|id| track_ids.contains(id))
        );

        let m = &s.map;
        let feature_ids: Vec<i64> = m
            .lanes
            .iter()
            .map(|f| f.id)
            .chain(m.road_lines.iter().map(|f| f.id))
            .chain(m.road_edges.iter().map(|f| f.id))
            .chain(m.stop_signs.iter().map(|f| f.id))
            .chain(m.crosswalks.iter().map(|f| f.id))
            .chain(m.speed_bumps.iter().map(|f| f.id))
            .collect();
        assert_eq!(
            feature_ids.iter().collect::<HashSet<_>>().len(),
            feature_ids.len(),
            "{}: map ids repeat",
            s.id
        );
        assert_eq!(s.signals.len(), 91);
    }
}

#[test]
fn generation_is_deterministic_and_ids_unique() {
    assert_eq!(generate_scenario(SEED, 3), sample()[3]);
    let ids: HashSet<String> = (0..150).map(|i| generate_scenario(SEED, i).id).collect();
    assert_eq!(ids.len(), 150);
    let other = generate_scenario(SEED + 1, 0);
    assert_ne!(other.id, sample()[0].id);
    assert_ne!(other.encode(), sample()[0].encode());
}

#[test]
fn scenarios_survive_a_proto_round_trip() {
    for s in sample() {
        let decoded = Scenario::decode(&s.encode()).unwrap();
        assert_eq!(&decoded, s, "{}", s.id);
    }
}

#[test]
fn some_states_are_invalid_as_in_real_data() {
    let (mut invalid, mut total, mut partial_tracks) = (0, 0, 0);
    for s in sample() {
        for track in &s.tracks {
            let blank = track.states.iter().filter(|st| !st.valid).count();
            assert!(
                blank < 90,
                "{}: track {} has almost no states",
                s.id,
                track.id
            );
            assert!(
                track
                    .states
                    .iter()
                    .filter(|st| !st.valid)
                    .all(|st| *st == ObjectState::default())
            );
            invalid += blank;
            total += 91;
            partial_tracks += usize::from(blank > 0);
        }
    }
    let fraction = invalid as f64 / total as f64;
    assert!((0.03..0.4).contains(&fraction), "{fraction}");
    assert!(partial_tracks > SAMPLE * 3, "{partial_tracks}");
}
