//! The Waymo motion metrics' overlap rate on hand-built scenarios, one rule or edge case of
//! `shared/spec/waymo_motion_metrics.md` per test: boxes must overlap with positive area up to
//! the measurement step, which objects and box sizes count, and the most confident mode (the
//! first argmax of the normalised confidences) is the one tested.

use crate::common::metrics::{
    BREAKDOWN_STEPS, assert_close, at, gt_points, object, prediction, report, scenario, shifted,
    vehicle,
};
use recoat::womd::timing::CURRENT_STEP;
use recoat::womd::{ObjectState, Scenario};

/// A vehicle along +x at 12.5 m/s (point i at x = 6.25 (i + 1), y = 0, boxes 4 × 2, 2.25 m
/// apart) predicted by the given modes, next to a parked 2 × 2 object (track 2) centred at
/// `parked`; the overlap rates at steps 5, 9, 15.
fn overlap_rates(
    parked: [f64; 2],
    edit: impl Fn(&mut Scenario),
    modes: impl Fn(&[[f32; 2]]) -> Vec<(Vec<[f32; 2]>, f32)>,
) -> [f64; 3] {
    let mut parked = vehicle(2, parked, 0.0);
    for state in &mut parked.states {
        state.length = 2.0;
    }
    let mut s = scenario("s", vec![vehicle(1, [0.0, 0.0], 12.5), parked], &[0]);
    edit(&mut s);
    let p = prediction(
        &s,
        vec![object(&s.tracks[0], modes(&gt_points(&s.tracks[0])))],
    );
    let r = report(&s, &p);
    BREAKDOWN_STEPS.map(|step| at(&r, &format!("VEHICLE_{step}")).overlap_rate)
}

fn ground_truth_mode(points: &[[f32; 2]]) -> Vec<(Vec<[f32; 2]>, f32)> {
    vec![(points.to_vec(), 1.0)]
}

#[test]
fn overlap_needs_positive_area_and_counts_up_to_the_measurement_step() {
    // Point 7 (track step 50) is at x = 50: its box spans x 48..52, y -1..1.
    let no_edit = |_: &mut Scenario| {};
    assert_eq!(
        overlap_rates([50.0, 2.0], no_edit, ground_truth_mode),
        [0.0; 3],
        "sides touch"
    );
    assert_eq!(
        overlap_rates([53.0, 0.0], no_edit, ground_truth_mode),
        [0.0; 3],
        "ends touch"
    );
    assert_eq!(
        overlap_rates([53.0, 2.0], no_edit, ground_truth_mode),
        [0.0; 3],
        "corners touch"
    );
    assert_eq!(
        overlap_rates([50.0, 1.99], no_edit, ground_truth_mode),
        [0.0, 1.0, 1.0]
    );
    assert_eq!(
        overlap_rates([52.99, 0.0], no_edit, ground_truth_mode),
        [0.0, 1.0, 1.0]
    );
    // The same car at point 2 (x = 18.75) overlaps within the first horizon already.
    assert_eq!(
        overlap_rates([18.75, 1.5], no_edit, ground_truth_mode),
        [1.0; 3]
    );
}

#[test]
fn overlap_candidates_and_box_sizes() {
    let overlapping = [50.0, 1.5];
    // A candidate must be valid at the current step, even if valid when the boxes meet.
    let parked_invalid_now = |s: &mut Scenario| s.tracks[1].states[CURRENT_STEP].valid = false;
    assert_eq!(
        overlap_rates(overlapping, parked_invalid_now, ground_truth_mode),
        [0.0; 3]
    );
    // ... and valid at the step compared.
    let parked_invalid_then = |s: &mut Scenario| s.tracks[1].states[50].valid = false;
    assert_eq!(
        overlap_rates(overlapping, parked_invalid_then, ground_truth_mode),
        [0.0; 3]
    );
    // The predicted box takes the object's own size at that step, valid or not.
    let own_invalid = |s: &mut Scenario| s.tracks[0].states[50].valid = false;
    assert_eq!(
        overlap_rates(overlapping, own_invalid, ground_truth_mode),
        [0.0, 1.0, 1.0]
    );
    let own_invalid_without_size = |s: &mut Scenario| {
        s.tracks[0].states[50] = ObjectState {
            valid: false,
            ..Default::default()
        };
    };
    assert_eq!(
        overlap_rates(overlapping, own_invalid_without_size, ground_truth_mode),
        [0.0; 3]
    );
    let own_narrow = |s: &mut Scenario| s.tracks[0].states[50].width = 0.5;
    assert_eq!(
        overlap_rates(overlapping, own_narrow, ground_truth_mode),
        [0.0; 3]
    );
    // Other predicted objects count by their ground truth, not their predictions: the parked
    // car's mode is far away, but vehicle 1 still hits its ground truth.
    let s = scenario(
        "s",
        vec![vehicle(1, [0.0, 0.0], 12.5), vehicle(2, overlapping, 0.0)],
        &[0, 1],
    );
    let far = shifted(&gt_points(&s.tracks[1]), 0.0, 500.0);
    let p = prediction(
        &s,
        vec![
            object(&s.tracks[0], ground_truth_mode(&gt_points(&s.tracks[0]))),
            object(&s.tracks[1], vec![(far, 1.0)]),
        ],
    );
    assert_close(at(&report(&s, &p), "VEHICLE_15").overlap_rate, 0.5);
}

#[test]
fn overlap_uses_the_first_argmax_of_the_normalised_confidences() {
    let parked = [50.0, 1.5];
    let no_edit = |_: &mut Scenario| {};
    // Mode "clear" is 10 m to the side; mode "hit" is the ground truth through the parked car.
    let modes = |confidences: &'static [(bool, f32)]| {
        move |points: &[[f32; 2]]| {
            confidences
                .iter()
                .map(|&(hits, c)| {
                    (
                        if hits {
                            points.to_vec()
                        } else {
                            shifted(points, 0.0, 10.0)
                        },
                        c,
                    )
                })
                .collect::<Vec<_>>()
        }
    };
    let rate =
        |confidences: &'static [(bool, f32)]| overlap_rates(parked, no_edit, modes(confidences))[2];
    assert_eq!(rate(&[(false, 0.3), (true, 0.4)]), 1.0);
    assert_eq!(
        rate(&[(false, 0.4), (true, 0.4)]),
        0.0,
        "ties go to the first"
    );
    assert_eq!(
        rate(&[(true, 0.4), (false, 0.4)]),
        1.0,
        "ties go to the first"
    );
    assert_eq!(
        rate(&[(false, 0.0), (true, 0.0)]),
        0.0,
        "zero sum: all 1/n, the first"
    );
    assert_eq!(
        rate(&[(false, -1.0), (true, 1.0)]),
        0.0,
        "zero sum with mixed signs"
    );
    assert_eq!(
        rate(&[(false, -0.2), (true, -0.1)]),
        0.0,
        "a negative sum flips the order"
    );
    // Normalised over all 7 modes, then cut to the first 6: the 7th is never chosen.
    let seventh: &'static [(bool, f32)] = &[
        (false, 0.1),
        (false, 0.1),
        (false, 0.1),
        (false, 0.1),
        (false, 0.1),
        (false, 0.1),
        (true, 0.9),
    ];
    assert_eq!(rate(seventh), 0.0);
}
