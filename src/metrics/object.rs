//! What one predicted object adds to the metrics (`ComputeAllMetrics` for one
//! `MultimodalPrediction`, spec §3). Written for a group of jointly predicted objects, of which
//! the motion challenge's single object is the one-member case.
//!
//! Arithmetic follows the op: predicted points are f32, ground truth is rounded to f32, and
//! distances, rotations and box corners are computed in f64 from those values.
//!
//! Each value is computed once and read wherever the op reads it: the ground truth of the
//! overlap candidates once per scenario, a member's ground truth, speed scale and heading
//! rotation once per group, a mode's displacements once per point (the ADE of every horizon is
//! a running sum over them, in the same order, so the same bits), and the predicted headings
//! once per segment.

use super::classify::{TrajectoryType, classify_track};
use super::config::{MetricsConfig, StepConfig, track_step};
use super::geometry::OrientedBox;
use super::ground_truth::GtState;
use super::reads::{Steps, member_reads, scenario_reads};
use crate::womd::timing::{CURRENT_STEP, PREDICTION_POINTS};
use crate::womd::{AgentType, Scenario, Track};

/// Objects predicted together, with their modes in submission order.
pub(crate) struct Group<'a> {
    /// The members' ground-truth tracks.
    pub tracks: Vec<&'a Track>,
    pub modes: Vec<Mode<'a>>,
}

/// One mode: a confidence and, per member in `Group::tracks` order, its 16 points (borrowed
/// as the predictions hold them, so that building a group allocates nothing per mode).
pub(crate) struct Mode<'a> {
    pub confidence: f32,
    pub points: &'a [Vec<[f32; 2]>],
}

/// What one group adds to the bundle of its type at one measurement step.
#[derive(Debug, Default)]
pub(crate) struct StepContribution {
    pub min_ade: Option<f64>,
    pub min_fde: Option<f64>,
    /// `None` when the ground truth at the measurement step is invalid.
    pub missed: Option<bool>,
    pub overlapped: bool,
    /// The trajectory-type bucket of the mAP samples; `None` when the track is not classified
    /// (and the samples are empty).
    pub bucket: Option<usize>,
    /// The mAP and soft-mAP samples, (confidence, true positive).
    pub samples: Vec<(f32, bool)>,
    pub soft_samples: Vec<(f32, bool)>,
}

/// A group's contributions, one per configured step, to the bundles of `agent_type`.
#[derive(Debug)]
pub(crate) struct GroupContribution {
    pub agent_type: AgentType,
    pub steps: Vec<StepContribution>,
}

/// Evaluates the validated groups of one scenario (non-empty modes of 16 finite points, 91-state
/// tracks), sharing what they all read of the scenario, and hands each group's contribution to
/// `add` (one value, refilled per group, so that its sample lists are allocated once). Gives the
/// number of ground-truth states the metrics read that are flagged valid with a non-finite field
/// (read as invalid; see the `reads` module).
pub(crate) fn evaluate_groups(
    config: &MetricsConfig,
    scenario: &Scenario,
    groups: &[Group],
    mut add: impl FnMut(&GroupContribution),
) -> u64 {
    let truth = ScenarioTruth::new(config, scenario);
    let mut non_finite = truth.non_finite;
    let mut contribution = GroupContribution {
        agent_type: AgentType::Unset,
        steps: (config.steps.iter())
            .map(|_| StepContribution::default())
            .collect(),
    };
    for group in groups {
        evaluate(config, &truth, group, &mut contribution);
        add(&contribution);
        non_finite += (group.tracks.iter())
            .map(|track| member_reads(track, truth.read_points).flagged_non_finite(track))
            .sum::<u64>();
    }
    non_finite
}

/// The last prediction point any configured step measures at.
fn last_point(config: &MetricsConfig) -> usize {
    config
        .steps
        .iter()
        .map(|s| s.measurement_step)
        .max()
        .unwrap_or(0)
}

/// Evaluates one validated group into `contribution`, which has one entry per configured step.
fn evaluate(
    config: &MetricsConfig,
    truth: &ScenarioTruth,
    group: &Group,
    contribution: &mut GroupContribution,
) {
    let first_k = &group.modes[..group.modes.len().min(config.max_predictions)];
    let last_point = last_point(config);
    let first_overlap = first_overlapping_point(config, truth, group, last_point);
    let bucket = group_trajectory_type(config, group).map(TrajectoryType::bucket);
    let members: Vec<MemberTruth> = group
        .tracks
        .iter()
        .map(|track| MemberTruth::new(config, track, last_point))
        .collect();
    // Per mode of the first K, per member, per step: the ADE up to the step and the distance
    // there, from the member's displacements (ADE as running sums).
    let steps = config.steps.len();
    let mut distances = Vec::with_capacity(first_k.len() * members.len() * steps);
    for mode in first_k {
        for (member, points) in members.iter().zip(mode.points) {
            let displacements = Displacements::new(member, points, last_point);
            distances.extend(config.steps.iter().map(|step| {
                let point = step.measurement_step;
                (displacements.average(point), displacements.at[point])
            }));
        }
    }
    let (distances, count) = (&distances, members.len());
    let per_member = |mode: usize, step: usize| {
        (0..count).map(move |member| distances[(mode * count + member) * steps + step])
    };
    let order = confidence_order(first_k);
    let mut matches = Vec::with_capacity(first_k.len());
    contribution.agent_type = group_agent_type(group);
    for (step_index, (step, out)) in (config.steps.iter().zip(&mut contribution.steps)).enumerate()
    {
        matches.clear();
        matches.extend((first_k.iter()).map(|mode| mode_matches(step, step_index, &members, mode)));
        out.min_ade = min_over_modes(first_k.len(), |mode| {
            joint_mean(per_member(mode, step_index).map(|d| d.0), count)
        });
        out.min_fde = min_over_modes(first_k.len(), |mode| {
            joint_mean(per_member(mode, step_index).map(|d| d.1), count)
        });
        out.missed = missed(&matches);
        out.overlapped = first_overlap.is_some_and(|first| first <= step.measurement_step);
        out.bucket = bucket;
        out.samples.clear();
        out.soft_samples.clear();
        if bucket.is_some() {
            precision_samples(
                first_k,
                &order,
                &matches,
                &mut out.samples,
                &mut out.soft_samples,
            );
        }
    }
}

/// Per configured step, whether each of the first K modes matches there, as the metrics decide
/// it (`None` where the ground truth at the step is invalid).
pub(super) fn step_matches(config: &MetricsConfig, group: &Group) -> Vec<Vec<Option<bool>>> {
    let first_k = &group.modes[..group.modes.len().min(config.max_predictions)];
    let last_point = last_point(config);
    let members: Vec<MemberTruth> = group
        .tracks
        .iter()
        .map(|track| MemberTruth::new(config, track, last_point))
        .collect();
    (config.steps.iter().enumerate())
        .map(|(index, step)| {
            (first_k.iter())
                .map(|mode| mode_matches(step, index, &members, mode))
                .collect()
        })
        .collect()
}

/// What every group of one scenario reads of the other tracks: the overlap candidates (the
/// tracks valid at the current step) at each prediction point 0..=last. Also counts the states
/// it reads that are flagged valid with a non-finite field.
pub(crate) struct ScenarioTruth {
    candidates: Vec<Candidate>,
    /// `points` per candidate, candidate after candidate: its state at each point 0..=last.
    states: Vec<CandidateState>,
    points: usize,
    /// The track steps of points 0..=last.
    read_points: Steps,
    non_finite: u64,
}

impl ScenarioTruth {
    fn new(config: &MetricsConfig, scenario: &Scenario) -> Self {
        let points = last_point(config) + 1;
        let read_points = Steps::points(points - 1);
        let mut candidates = Vec::with_capacity(scenario.tracks.len());
        let mut states = Vec::with_capacity(scenario.tracks.len() * points);
        let mut non_finite = 0;
        for track in &scenario.tracks {
            let candidate = GtState::of(track, CURRENT_STEP).valid;
            non_finite += scenario_reads(candidate, read_points).flagged_non_finite(track);
            if !candidate {
                continue;
            }
            let first = states.len();
            states.extend((0..points).map(|point| {
                let gt = GtState::of(track, track_step(point));
                CandidateState::new(&gt)
            }));
            candidates.push(Candidate {
                id: track.id,
                reach: Reach::union(states[first..].iter().map(|s| s.reach)),
            });
        }
        Self {
            candidates,
            states,
            points,
            read_points,
            non_finite,
        }
    }

    /// Candidate `index`'s state at `point`.
    fn state(&self, index: usize, point: usize) -> &CandidateState {
        &self.states[index * self.points + point]
    }
}

/// An axis-aligned box that holds the corners of every box of a given centre and size,
/// whatever its heading: cheap to test, so that most pairs never need their exact boxes.
#[derive(Clone, Copy)]
struct Reach {
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Reach {
    /// The reach of nothing, which touches nothing.
    const NOWHERE: Reach = Reach {
        lo: [f64::INFINITY; 2],
        hi: [f64::NEG_INFINITY; 2],
    };

    /// The smallest box holding all of `reaches` (min and max round nothing).
    fn union(reaches: impl Iterator<Item = Reach>) -> Self {
        reaches.fold(Self::NOWHERE, |all, r| Reach {
            lo: [all.lo[0].min(r.lo[0]), all.lo[1].min(r.lo[1])],
            hi: [all.hi[0].max(r.hi[0]), all.hi[1].max(r.hi[1])],
        })
    }

    /// The corners of `OrientedBox::new(center, _, length, width)` are at most `|L|/2 + |W|/2`
    /// from the centre along either axis in exact arithmetic; the slack covers the rounding of
    /// their computation, of these bounds and of the comparisons in [`Reach::touches`] many
    /// times over.
    fn new(center: [f64; 2], length: f64, width: f64) -> Self {
        let half_extent = length.abs() / 2.0 + width.abs() / 2.0;
        let reach =
            half_extent * 1.001 + 1e-6 * (1.0 + center[0].abs() + center[1].abs() + half_extent);
        Self {
            lo: [center[0] - reach, center[1] - reach],
            hi: [center[0] + reach, center[1] + reach],
        }
    }

    /// False only where nothing inside this box can touch `[lo, hi]`. Evaluated without
    /// branches: most candidates fail it, in no predictable pattern.
    fn touches(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        (self.lo[0] <= hi[0])
            & (lo[0] <= self.hi[0])
            & (self.lo[1] <= hi[1])
            & (lo[1] <= self.hi[1])
    }
}

/// An overlap candidate: its id and the reach of its boxes at all points where it is valid.
struct Candidate {
    id: i32,
    reach: Reach,
}

/// An overlap candidate's ground truth at one point, as its box's reach and the f32 values of
/// the box (`Reach::NOWHERE` where the state is invalid: it touches nothing).
struct CandidateState {
    reach: Reach,
    x: f32,
    y: f32,
    heading: f32,
    length: f32,
    width: f32,
}

impl CandidateState {
    fn new(gt: &GtState) -> Self {
        let reach = match gt.valid {
            true => Reach::new(gt.center(), f64::from(gt.length), f64::from(gt.width)),
            false => Reach::NOWHERE,
        };
        Self {
            reach,
            x: gt.x,
            y: gt.y,
            heading: gt.heading,
            length: gt.length,
            width: gt.width,
        }
    }

    fn oriented_box(&self) -> OrientedBox {
        OrientedBox::new(
            [f64::from(self.x), f64::from(self.y)],
            f64::from(self.heading),
            f64::from(self.length),
            f64::from(self.width),
        )
    }
}

/// One member's ground truth as the metrics read it.
struct MemberTruth {
    /// The centre at each prediction point 0..=last where the state is valid.
    centers: [Option<[f64; 2]>; PREDICTION_POINTS],
    /// Per configured step, the valid state at its measurement point: the centre and
    /// `(sin, cos)` of the rotation by minus its heading.
    frames: Vec<Option<([f64; 2], (f64, f64))>>,
    /// The speed scale of the miss thresholds, from the speed at the current step.
    scale: f64,
}

impl MemberTruth {
    fn new(config: &MetricsConfig, track: &Track, last: usize) -> Self {
        let mut centers = [None; PREDICTION_POINTS];
        for (point, center) in centers.iter_mut().enumerate().take(last + 1) {
            let gt = GtState::of(track, track_step(point));
            *center = gt.valid.then(|| gt.center());
        }
        let frames = config
            .steps
            .iter()
            .map(|step| {
                let gt = GtState::of(track, track_step(step.measurement_step));
                gt.valid
                    .then(|| (gt.center(), f64::from(-gt.heading).sin_cos()))
            })
            .collect();
        Self {
            centers,
            frames,
            scale: config.speed_scale(GtState::of(track, CURRENT_STEP).speed()),
        }
    }

    /// `IsMatch` for this member at configured step `step_index`: the error rotated into the
    /// ground-truth heading frame at the measurement step, scaled by the speed at the current
    /// step, within both thresholds (on the threshold is a hit: a miss needs a strict `>`).
    /// `None` if the ground truth is invalid.
    fn matches(&self, step: &StepConfig, step_index: usize, points: &[[f32; 2]]) -> Option<bool> {
        let ([x, y], (sin, cos)) = self.frames[step_index]?;
        let point = step.measurement_step;
        let (dx, dy) = (
            f64::from(points[point][0]) - x,
            f64::from(points[point][1]) - y,
        );
        let longitudinal = (dx * cos - dy * sin) / self.scale;
        let lateral = (dx * sin + dy * cos) / self.scale;
        Some(
            !(lateral.abs() > f64::from(step.lateral_miss_threshold)
                || longitudinal.abs() > f64::from(step.longitudinal_miss_threshold)),
        )
    }
}

/// One member's predicted points against its ground truth.
struct Displacements {
    /// Distance to the ground truth at each point 0..=last, if that is valid.
    at: [Option<f64>; PREDICTION_POINTS],
    /// The (total, count) of the defined distances at points 0..=p, summed in point order.
    running: [(f64, usize); PREDICTION_POINTS],
}

impl Displacements {
    fn new(member: &MemberTruth, points: &[[f32; 2]], last: usize) -> Self {
        let mut at = [None; PREDICTION_POINTS];
        let mut running = [(0.0, 0); PREDICTION_POINTS];
        let (mut total, mut count) = (0.0, 0usize);
        for point in 0..=last {
            at[point] = member.centers[point].map(|[x, y]| {
                let (dx, dy) = (
                    f64::from(points[point][0]) - x,
                    f64::from(points[point][1]) - y,
                );
                // Not `hypot`, which guards against an overflow that metres cannot reach and
                // made eval measurably slower (docs/benchmarks.md); the two differ by at most an ulp.
                (dx * dx + dy * dy).sqrt()
            });
            if let Some(d) = at[point] {
                total += d;
                count += 1;
            }
            running[point] = (total, count);
        }
        Self { at, running }
    }

    /// ADE over the 2 Hz points 0..=last with valid ground truth (not the 10 Hz steps; spec §3).
    fn average(&self, last: usize) -> Option<f64> {
        let (total, count) = self.running[last];
        (count > 0).then(|| total / count as f64)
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

/// The minimum over the modes `0..modes` with a defined value.
fn min_over_modes(modes: usize, value: impl Fn(usize) -> Option<f64>) -> Option<f64> {
    (0..modes).filter_map(value).reduce(f64::min)
}

/// The mean of the members' values, or `None` if any member has none (spec §3, minADE).
fn joint_mean(values: impl Iterator<Item = Option<f64>>, members: usize) -> Option<f64> {
    let total = values.sum::<Option<f64>>()?;
    Some(total / members as f64)
}

/// A joint mode matches when every member does; undefined if any member is, even after a
/// member that misses (`IsTruePositive` measures every member before it thresholds any; checked
/// against the op's joint mode).
fn mode_matches(
    step: &StepConfig,
    step_index: usize,
    members: &[MemberTruth],
    mode: &Mode,
) -> Option<bool> {
    members
        .iter()
        .zip(mode.points)
        .map(|(member, points)| member.matches(step, step_index, points))
        .try_fold(true, |all, m| Some(m? && all))
}

/// Miss rate sample: 0 at the first defined match in submission order, 1 if the defined modes
/// all miss, none if no mode is defined.
fn missed(matches: &[Option<bool>]) -> Option<bool> {
    let mut defined = matches.iter().flatten().peekable();
    defined.peek()?;
    Some(!defined.any(|&m| m))
}

/// The indices of `modes` by descending confidence (a stable sort, so ties keep their order).
fn confidence_order(modes: &[Mode]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..modes.len()).collect();
    order.sort_by(|&a, &b| modes[b].confidence.total_cmp(&modes[a].confidence));
    order
}

/// The mAP and soft-mAP samples: modes by descending confidence (`order`), undefined ones
/// skipped; only the first match is a TP. mAP counts later matches as FPs, soft mAP drops them.
/// Equal confidences may come in any order (the C++ `std::sort` is unstable) without changing
/// the samples, since at most the tie's first match can be the TP.
fn precision_samples(
    modes: &[Mode],
    order: &[usize],
    matches: &[Option<bool>],
    samples: &mut Vec<(f32, bool)>,
    soft_samples: &mut Vec<(f32, bool)>,
) {
    let mut found = false;
    for &index in order {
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
///
/// Reaches rule out most pairs before any box is built: a member is compared only with the
/// candidates whose reach over all points touches its own, and its exact box (its heading
/// costs trigonometry) is only built at points where one of their reaches touches its reach.
fn first_overlapping_point(
    config: &MetricsConfig,
    truth: &ScenarioTruth,
    group: &Group,
    last: usize,
) -> Option<usize> {
    let mode = &group.modes[overlap_mode(config, &group.modes)];
    let mut members: Vec<MemberPath> = (group.tracks.iter().zip(mode.points))
        .map(|(track, points)| MemberPath::new(truth, track, points, last))
        .collect();
    (0..=last).find(|&point| {
        members.iter_mut().any(|member| {
            let (length, width, reach) = member.sizes[point];
            let mut predicted = None;
            member.near.iter().any(|&index| {
                let other = truth.state(index, point);
                other.reach.touches(reach.lo, reach.hi) && {
                    let (predicted, (lo, hi)) = predicted.get_or_insert_with(|| {
                        let predicted = member.path.predicted_box(point, length, width);
                        (predicted, predicted.bounds())
                    });
                    other.reach.touches(*lo, *hi) && predicted.overlaps(&other.oriented_box())
                }
            })
        })
    })
}

/// A member's predicted path for the overlap rate, its box's size and reach at each point
/// 0..=last, and the candidates whose reach touches its own over all those points.
struct MemberPath<'a> {
    path: PredictedPath<'a>,
    sizes: [(f64, f64, Reach); PREDICTION_POINTS],
    near: Vec<usize>,
}

impl<'a> MemberPath<'a> {
    fn new(truth: &ScenarioTruth, track: &Track, points: &'a [[f32; 2]], last: usize) -> Self {
        let path = PredictedPath::new(points);
        let mut sizes = [(0.0, 0.0, Reach::NOWHERE); PREDICTION_POINTS];
        for (point, size) in sizes.iter_mut().enumerate().take(last + 1) {
            let own = GtState::of(track, track_step(point));
            let (length, width) = (f64::from(own.length), f64::from(own.width));
            *size = (length, width, Reach::new(path.center(point), length, width));
        }
        let reach = Reach::union(sizes.iter().map(|s| s.2));
        let near = (truth.candidates.iter().enumerate())
            .filter(|(_, other)| (other.id != track.id) & other.reach.touches(reach.lo, reach.hi))
            .map(|(index, _)| index)
            .collect();
        Self { path, sizes, near }
    }
}

/// The box of an object of the given size at `point` of its predicted trajectory, heading
/// along the trajectory (`PredictionToPolygon`). Only the joint predictor (`network`) asks for one
/// from outside.
#[cfg(feature = "network")]
pub(crate) fn predicted_box(
    points: &[[f32; 2]],
    point: usize,
    length: f64,
    width: f64,
) -> OrientedBox {
    PredictedPath::new(points).predicted_box(point, length, width)
}

/// A predicted trajectory whose box headings are asked for point by point: each segment's
/// direction, and its sine and cosine, are computed once however many headings use them.
struct PredictedPath<'a> {
    points: &'a [[f32; 2]],
    /// Per segment k (point k to point k + 1): its direction, and the direction's (sin, cos).
    angles: [Option<f64>; PREDICTION_POINTS - 1],
    sin_cos: [Option<(f64, f64)>; PREDICTION_POINTS - 1],
}

impl<'a> PredictedPath<'a> {
    fn new(points: &'a [[f32; 2]]) -> Self {
        Self {
            points,
            angles: [None; PREDICTION_POINTS - 1],
            sin_cos: [None; PREDICTION_POINTS - 1],
        }
    }

    fn angle(&mut self, segment: usize) -> f64 {
        let points = self.points;
        *self.angles[segment].get_or_insert_with(|| {
            let [x0, y0] = points[segment].map(f64::from);
            let [x1, y1] = points[segment + 1].map(f64::from);
            (y1 - y0).atan2(x1 - x0)
        })
    }

    fn sin_cos(&mut self, segment: usize) -> (f64, f64) {
        match self.sin_cos[segment] {
            Some(sin_cos) => sin_cos,
            None => {
                let angle = self.angle(segment);
                *self.sin_cos[segment].insert((angle.sin(), angle.cos()))
            }
        }
    }

    /// Heading of the box at `point`: the direction to the next point at the start, from the
    /// previous one at the end, and their circular mean in between.
    fn heading(&mut self, point: usize) -> f64 {
        match point {
            0 => self.angle(0),
            p if p == PREDICTION_POINTS - 1 => self.angle(p - 1),
            p => {
                let ((sin_a, cos_a), (sin_b, cos_b)) = (self.sin_cos(p), self.sin_cos(p - 1));
                (sin_a + sin_b).atan2(cos_a + cos_b)
            }
        }
    }

    fn center(&self, point: usize) -> [f64; 2] {
        self.points[point].map(f64::from)
    }

    fn predicted_box(&mut self, point: usize, length: f64, width: f64) -> OrientedBox {
        OrientedBox::new(self.center(point), self.heading(point), length, width)
    }
}

/// Heading of a predicted box at `point` (see [`PredictedPath::heading`]).
#[cfg(test)]
fn predicted_heading(points: &[[f32; 2]], point: usize) -> f64 {
    PredictedPath::new(points).heading(point)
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
                points: &[],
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
        let (mut samples, mut soft_samples) = (Vec::new(), Vec::new());
        let order = confidence_order(&modes);
        precision_samples(&modes, &order, &matches, &mut samples, &mut soft_samples);
        assert_eq!(samples, [(0.5, true), (0.2, false), (0.1, false)]);
        assert_eq!(soft_samples, [(0.5, true), (0.2, false)]);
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
