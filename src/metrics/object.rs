//! What one predicted object adds to the metrics (`ComputeAllMetrics` for one
//! `MultimodalPrediction`, spec §3). Written for a group of jointly predicted objects, of which
//! the motion challenge's single object is the one-member case.
//!
//! Arithmetic follows the op: predicted points are f32, ground truth is rounded to f32, and
//! distances, rotations and box corners are computed in f64 from those values.

use super::classify::{TrajectoryType, classify_track};
use super::config::{CURRENT_TRACK_STEP, MetricsConfig, PREDICTION_POINTS, StepConfig, track_step};
use super::geometry::OrientedBox;
use super::ground_truth::GtState;
use crate::womd::{AgentType, Scenario, Track};

/// Objects predicted together, with their modes in submission order.
pub(crate) struct Group<'a> {
    /// The members' ground-truth tracks.
    pub tracks: Vec<&'a Track>,
    pub modes: Vec<Mode<'a>>,
}

/// One mode: a confidence and, per member in `Group::tracks` order, its 16 points.
pub(crate) struct Mode<'a> {
    pub confidence: f32,
    pub points: Vec<&'a [[f32; 2]]>,
}

/// What one group adds to the bundle of its type at one measurement step.
#[derive(Debug)]
pub(crate) struct StepContribution {
    pub min_ade: Option<f64>,
    pub min_fde: Option<f64>,
    /// `None` when the ground truth at the measurement step is invalid.
    pub missed: Option<bool>,
    pub overlapped: bool,
    /// `None` when the track is not classified.
    pub precision: Option<PrecisionContribution>,
}

/// One object's mAP samples, (confidence, true positive), for its trajectory-type bucket.
#[derive(Debug)]
pub(crate) struct PrecisionContribution {
    pub bucket: usize,
    pub samples: Vec<(f32, bool)>,
    pub soft_samples: Vec<(f32, bool)>,
}

/// A group's contributions, one per configured step, to the bundles of `agent_type`.
#[derive(Debug)]
pub(crate) struct GroupContribution {
    pub agent_type: AgentType,
    pub steps: Vec<StepContribution>,
}

/// Evaluates a validated group (non-empty modes of 16 finite points, 91-state tracks).
pub(crate) fn evaluate(
    config: &MetricsConfig,
    scenario: &Scenario,
    group: &Group,
) -> GroupContribution {
    let first_k = &group.modes[..group.modes.len().min(config.max_predictions)];
    let last_point = config
        .steps
        .iter()
        .map(|s| s.measurement_step)
        .max()
        .unwrap_or(0);
    let first_overlap = first_overlapping_point(config, scenario, group, last_point);
    let bucket = group_trajectory_type(config, group).map(TrajectoryType::bucket);
    let steps = config
        .steps
        .iter()
        .map(|step| {
            let matches: Vec<Option<bool>> = first_k
                .iter()
                .map(|mode| mode_matches(config, step, &group.tracks, mode))
                .collect();
            StepContribution {
                min_ade: min_over_modes(first_k, |mode| {
                    joint_mean(&group.tracks, mode, |track, points| {
                        average_displacement(track, points, step.measurement_step)
                    })
                }),
                min_fde: min_over_modes(first_k, |mode| {
                    joint_mean(&group.tracks, mode, |track, points| {
                        displacement_at(track, points, step.measurement_step)
                    })
                }),
                missed: missed(&matches),
                overlapped: first_overlap.is_some_and(|point| point <= step.measurement_step),
                precision: bucket.map(|bucket| precision_samples(bucket, first_k, &matches)),
            }
        })
        .collect();
    GroupContribution {
        agent_type: group_agent_type(group),
        steps,
    }
}

/// The group's type bucket: the highest-priority member type (`GetObjectTypePriority`).
pub(super) fn group_agent_type(group: &Group) -> AgentType {
    let priority = |t: AgentType| match t {
        AgentType::Unset => 0,
        AgentType::Other => 1,
        AgentType::Vehicle => 2,
        AgentType::Pedestrian => 3,
        AgentType::Cyclist => 4,
    };
    group
        .tracks
        .iter()
        .map(|t| t.agent_type)
        .max_by_key(|&t| priority(t))
        .unwrap_or(AgentType::Unset)
}

/// The group's mAP class: the highest-priority class among its classified members.
pub(super) fn group_trajectory_type(
    config: &MetricsConfig,
    group: &Group,
) -> Option<TrajectoryType> {
    group
        .tracks
        .iter()
        .filter_map(|track| classify_track(track, config.classifier))
        .max_by_key(|t| t.joint_priority())
}

/// The minimum over the modes with a defined value.
fn min_over_modes(modes: &[Mode], value: impl Fn(&Mode) -> Option<f64>) -> Option<f64> {
    modes.iter().filter_map(value).reduce(f64::min)
}

/// The mean of a per-member value, or `None` if any member has none (spec §3, minADE).
fn joint_mean(
    tracks: &[&Track],
    mode: &Mode,
    value: impl Fn(&Track, &[[f32; 2]]) -> Option<f64>,
) -> Option<f64> {
    let total = tracks
        .iter()
        .zip(&mode.points)
        .map(|(track, points)| value(track, points))
        .sum::<Option<f64>>()?;
    Some(total / tracks.len() as f64)
}

/// Distance from a predicted point to the ground truth, if that is valid.
fn displacement_at(track: &Track, points: &[[f32; 2]], point: usize) -> Option<f64> {
    let gt = GtState::of(track, track_step(point));
    gt.valid.then(|| {
        let [x, y] = gt.center();
        (f64::from(points[point][0]) - x).hypot(f64::from(points[point][1]) - y)
    })
}

/// ADE over the 2 Hz points 0..=last with valid ground truth (not the 10 Hz steps; spec §3).
fn average_displacement(track: &Track, points: &[[f32; 2]], last: usize) -> Option<f64> {
    let (total, count) = (0..=last)
        .filter_map(|point| displacement_at(track, points, point))
        .fold((0.0, 0usize), |(total, count), d| (total + d, count + 1));
    (count > 0).then(|| total / count as f64)
}

/// `IsMatch` for one member: the error rotated into the ground-truth heading frame at the
/// measurement step, scaled by the speed at the current step, within both thresholds
/// (on the threshold is a hit: a miss needs a strict `>`). `None` if the ground truth is invalid.
fn member_matches(
    config: &MetricsConfig,
    step: &StepConfig,
    track: &Track,
    points: &[[f32; 2]],
) -> Option<bool> {
    let point = step.measurement_step;
    let gt = GtState::of(track, track_step(point));
    if !gt.valid {
        return None;
    }
    let [x, y] = gt.center();
    let (dx, dy) = (
        f64::from(points[point][0]) - x,
        f64::from(points[point][1]) - y,
    );
    let (sin, cos) = f64::from(-gt.heading).sin_cos();
    let scale = config.speed_scale(GtState::of(track, CURRENT_TRACK_STEP).speed());
    let longitudinal = (dx * cos - dy * sin) / scale;
    let lateral = (dx * sin + dy * cos) / scale;
    Some(
        !(lateral.abs() > f64::from(step.lateral_miss_threshold)
            || longitudinal.abs() > f64::from(step.longitudinal_miss_threshold)),
    )
}

/// A joint mode matches when every member does; undefined if any member is, even after a
/// member that misses (`IsTruePositive` measures every member before it thresholds any; checked
/// against the op's joint mode).
pub(super) fn mode_matches(
    config: &MetricsConfig,
    step: &StepConfig,
    tracks: &[&Track],
    mode: &Mode,
) -> Option<bool> {
    tracks
        .iter()
        .zip(&mode.points)
        .map(|(track, points)| member_matches(config, step, track, points))
        .try_fold(true, |all, m| Some(m? && all))
}

/// Miss rate sample: 0 at the first defined match in submission order, 1 if the defined modes
/// all miss, none if no mode is defined.
fn missed(matches: &[Option<bool>]) -> Option<bool> {
    let mut defined = matches.iter().flatten().peekable();
    defined.peek()?;
    Some(!defined.any(|&m| m))
}

/// The mAP and soft-mAP samples: modes by descending confidence, undefined ones skipped; only
/// the first match is a TP. mAP counts later matches as FPs, soft mAP drops them. Equal
/// confidences may come in any order (the C++ `std::sort` is unstable) without changing the
/// samples, since at most the tie's first match can be the TP.
fn precision_samples(
    bucket: usize,
    modes: &[Mode],
    matches: &[Option<bool>],
) -> PrecisionContribution {
    let mut order: Vec<usize> = (0..modes.len()).collect();
    order.sort_by(|&a, &b| modes[b].confidence.total_cmp(&modes[a].confidence));
    let (mut samples, mut soft_samples) = (Vec::new(), Vec::new());
    let mut found = false;
    for index in order {
        let Some(is_match) = matches[index] else {
            continue;
        };
        let confidence = modes[index].confidence;
        samples.push((confidence, is_match && !found));
        if !(is_match && found) {
            soft_samples.push((confidence, is_match));
        }
        found |= is_match;
    }
    PrecisionContribution {
        bucket,
        samples,
        soft_samples,
    }
}

/// The mode the overlap rate tests: the first argmax, among the first K, of the confidences
/// normalised by the sum of all of them (1/n each if the sum is 0; spec §3, overlap 2), in f32
/// as `GetNormalizedConfidences`. With a negative sum the order flips, as there. The op's zero
/// padding up to K cannot win, since the normalised values sum to 1, so it is left out.
fn overlap_mode(config: &MetricsConfig, modes: &[Mode]) -> usize {
    let sum: f32 = modes.iter().map(|m| m.confidence).sum();
    let nominal = 1.0 / modes.len() as f32;
    let normalized = modes.iter().take(config.max_predictions).map(|mode| {
        if sum == 0.0 {
            nominal
        } else {
            mode.confidence / sum
        }
    });
    normalized
        .enumerate()
        .fold((0, f32::NEG_INFINITY), |best, (i, c)| {
            if c > best.1 { (i, c) } else { best }
        })
        .0
}

/// The first prediction point, up to `last`, at which a member's box in the most confident mode
/// overlaps the ground-truth box of another object (spec §3, overlap 3–5). Candidates are all
/// tracks valid at the current step, compared where they are valid; the member's box takes its
/// own ground-truth size at that step whether or not that state is valid.
fn first_overlapping_point(
    config: &MetricsConfig,
    scenario: &Scenario,
    group: &Group,
    last: usize,
) -> Option<usize> {
    let mode = &group.modes[overlap_mode(config, &group.modes)];
    let candidates: Vec<&Track> = scenario
        .tracks
        .iter()
        .filter(|t| GtState::of(t, CURRENT_TRACK_STEP).valid)
        .collect();
    (0..=last).find(|&point| {
        let step = track_step(point);
        group
            .tracks
            .iter()
            .zip(&mode.points)
            .any(|(track, points)| {
                let own = GtState::of(track, step);
                let predicted =
                    predicted_box(points, point, f64::from(own.length), f64::from(own.width));
                candidates
                    .iter()
                    .filter(|other| other.id != track.id)
                    .any(|other| {
                        let gt = GtState::of(other, step);
                        gt.valid
                            && predicted.overlaps(&OrientedBox::new(
                                gt.center(),
                                f64::from(gt.heading),
                                f64::from(gt.length),
                                f64::from(gt.width),
                            ))
                    })
            })
    })
}

/// The box of an object of the given size at `point` of its predicted trajectory, heading
/// along the trajectory (`PredictionToPolygon`).
pub(crate) fn predicted_box(
    points: &[[f32; 2]],
    point: usize,
    length: f64,
    width: f64,
) -> OrientedBox {
    OrientedBox::new(
        [f64::from(points[point][0]), f64::from(points[point][1])],
        predicted_heading(points, point),
        length,
        width,
    )
}

/// Heading of a predicted box from its neighbouring points: the direction to the next point at
/// the start, from the previous one at the end, and their circular mean in between.
fn predicted_heading(points: &[[f32; 2]], point: usize) -> f64 {
    let angle = |from: usize, to: usize| {
        let [x0, y0] = points[from].map(f64::from);
        let [x1, y1] = points[to].map(f64::from);
        (y1 - y0).atan2(x1 - x0)
    };
    match point {
        0 => angle(0, 1),
        p if p == PREDICTION_POINTS - 1 => angle(p - 1, p),
        p => {
            let (a, b) = (angle(p, p + 1), angle(p - 1, p));
            (a.sin() + b.sin()).atan2(a.cos() + b.cos())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn miss_needs_a_defined_mode() {
        assert_eq!(missed(&[None, None]), None);
        assert_eq!(missed(&[None, Some(false)]), Some(true));
        assert_eq!(missed(&[Some(false), None, Some(true)]), Some(false));
    }

    fn modes(confidences: &[f32]) -> Vec<Mode<'static>> {
        confidences
            .iter()
            .map(|&confidence| Mode {
                confidence,
                points: vec![],
            })
            .collect()
    }

    #[test]
    fn overlap_mode_is_the_first_argmax_of_normalised_confidences() {
        let config = MetricsConfig::default();
        assert_eq!(overlap_mode(&config, &modes(&[0.1, 0.4, 0.4, 0.1])), 1);
        assert_eq!(
            overlap_mode(&config, &modes(&[0.0, 0.0, 0.0])),
            0,
            "zero sum: all 1/n"
        );
        assert_eq!(
            overlap_mode(&config, &modes(&[-0.1, -0.3])),
            1,
            "negative sum flips the order"
        );
        // Normalised by all 7, the argmax is among the first 6.
        assert_eq!(
            overlap_mode(&config, &modes(&[0.1, 0.2, 0.1, 0.1, 0.1, 0.1, 0.9])),
            1
        );
    }

    #[test]
    fn later_matches_are_false_positives_for_map_and_dropped_for_soft_map() {
        let modes = modes(&[0.1, 0.5, 0.3, 0.2]);
        let matches = [Some(true), Some(true), None, Some(false)];
        let p = precision_samples(3, &modes, &matches);
        assert_eq!(p.samples, [(0.5, true), (0.2, false), (0.1, false)]);
        assert_eq!(p.soft_samples, [(0.5, true), (0.2, false)]);
    }

    #[test]
    fn predicted_heading_averages_on_the_circle() {
        let mut points = vec![[0.0f32, 0.0]; PREDICTION_POINTS];
        points[1] = [-1.0, 0.001];
        points[2] = [-2.0, -0.001];
        // Segments at about +π and -π: the circular mean is about π, the plain mean about 0.
        assert!((predicted_heading(&points, 1).abs() - std::f64::consts::PI).abs() < 1e-2);
        assert_eq!(predicted_heading(&points, 0), (0.001f32 as f64).atan2(-1.0));
    }
}
