//! The (confidence, true positive) samples of one mAP bucket and their VOC average precision
//! (`ComputeMeanAveragePrecision`, spec §4).
//!
//! Samples are kept as counts per distinct confidence, not as a list: the official sort puts
//! false positives before true positives at equal confidence, so the order of the samples — and
//! with it the PR curve — is fully determined by the counts. Memory grows with the number of
//! distinct confidences rather than with the number of scenarios; network scores are mostly
//! distinct, so in practice that is still up to one entry per scored trajectory (6 per object
//! per horizon), while every other metric is a fixed-size running sum.

use std::cmp::Ordering;
use std::collections::BTreeMap;

/// A confidence ordered by its f32 bits (`total_cmp`), with -0 folded into +0 because the C++
/// compares them equal. Confidences are validated finite before they get here.
#[derive(Debug, Clone, Copy)]
struct Confidence(f32);

impl Confidence {
    fn new(value: f32) -> Self {
        Self(if value == 0.0 { 0.0 } else { value })
    }
}

impl PartialEq for Confidence {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Confidence {}

impl PartialOrd for Confidence {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Confidence {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0)
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Counts {
    true_positives: u64,
    false_positives: u64,
}

/// The samples of one bucket plus `num_trajectories`, the ground-truth count used for recall.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct PrecisionSamples {
    by_confidence: BTreeMap<Confidence, Counts>,
    num_trajectories: u64,
}

impl PrecisionSamples {
    /// Adds one object's samples; the object counts towards recall if it gave any (spec §3).
    pub fn add_object(&mut self, samples: &[(f32, bool)]) {
        for &(confidence, true_positive) in samples {
            let counts = self
                .by_confidence
                .entry(Confidence::new(confidence))
                .or_default();
            if true_positive {
                counts.true_positives += 1;
            } else {
                counts.false_positives += 1;
            }
        }
        if !samples.is_empty() {
            self.num_trajectories += 1;
        }
    }

    pub fn merge(&mut self, other: &PrecisionSamples) {
        for (&confidence, counts) in &other.by_confidence {
            let mine = self.by_confidence.entry(confidence).or_default();
            mine.true_positives += counts.true_positives;
            mine.false_positives += counts.false_positives;
        }
        self.num_trajectories += other.num_trajectories;
    }

    /// The objects that gave samples: the ground-truth count of recall.
    pub fn objects(&self) -> u64 {
        self.num_trajectories
    }

    pub fn is_empty(&self) -> bool {
        self.by_confidence.is_empty()
    }

    /// The samples as (confidence, true positives, false positives) in ascending confidence, and
    /// the ground-truth count: what a saved partial evaluation holds.
    pub fn counts(&self) -> (Vec<(f32, u64, u64)>, u64) {
        let counts = self
            .by_confidence
            .iter()
            .map(|(c, n)| (c.0, n.true_positives, n.false_positives))
            .collect();
        (counts, self.num_trajectories)
    }

    /// The inverse of [`counts`](Self::counts).
    pub fn from_counts(counts: &[(f32, u64, u64)], num_trajectories: u64) -> Self {
        let mut samples = Self {
            by_confidence: BTreeMap::new(),
            num_trajectories,
        };
        for &(confidence, true_positives, false_positives) in counts {
            let entry = samples
                .by_confidence
                .entry(Confidence::new(confidence))
                .or_default();
            entry.true_positives += true_positives;
            entry.false_positives += false_positives;
        }
        samples
    }

    /// All-point interpolated VOC AP with the official arithmetic ([`voc_average_precision`]).
    pub fn average_precision(&self) -> f64 {
        let counts: Vec<(u64, u64)> = self
            .by_confidence
            .values()
            .map(|c| (c.true_positives, c.false_positives))
            .collect();
        voc_average_precision(&counts, self.num_trajectories)
    }
}

/// All-point interpolated VOC AP with the official arithmetic: precision and recall in f32,
/// walked from the lowest confidence up, adding `precision × Δrecall` (an f32 product) to a
/// double whenever the precision rises. `counts` holds (true positives, false positives) per
/// distinct confidence, ascending; 0 without samples.
///
/// Walking backwards needs no stored curve: the cumulative true-positive count at sample i
/// is the total minus the true positives after it.
pub(crate) fn voc_average_precision(counts: &[(u64, u64)], num_trajectories: u64) -> f64 {
    let total_true_positives: u64 = counts.iter().map(|c| c.0).sum();
    let total_samples: u64 = counts.iter().map(|c| c.0 + c.1).sum();
    if total_samples == 0 {
        return 0.0;
    }
    let num_trajectories = num_trajectories as f32;
    // (precision, recall) of the sample at 1-based rank `rank` with `true_positives` so far.
    let point = |true_positives: u64, rank: u64| {
        let positives = true_positives as f32;
        (positives / rank as f32, positives / num_trajectories)
    };
    let (mut true_positives, mut rank) = (total_true_positives, total_samples);
    let mut highest = point(true_positives, rank);
    let mut area = 0.0f64;
    let mut visit = |current: (f32, f32)| {
        if current.0 > highest.0 {
            area += f64::from(highest.0 * (highest.1 - current.1));
            highest = current;
        }
    };
    // Ascending confidence; within one confidence the true positives come last in the
    // official order, so first when walking backwards.
    for &(confidence_true_positives, confidence_false_positives) in counts {
        for _ in 0..confidence_true_positives {
            visit(point(true_positives, rank));
            true_positives -= 1;
            rank -= 1;
        }
        for _ in 0..confidence_false_positives {
            visit(point(true_positives, rank));
            rank -= 1;
        }
    }
    area + f64::from(highest.1 * highest.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(objects: &[&[(f32, bool)]]) -> PrecisionSamples {
        let mut samples = PrecisionSamples::default();
        for object in objects {
            samples.add_object(object);
        }
        samples
    }

    /// The textbook algorithm on an explicit list, to check the counted walk against.
    fn reference_ap(mut list: Vec<(f32, bool)>, num_trajectories: usize) -> f64 {
        list.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap().then(a.1.cmp(&b.1)));
        let mut tp = 0;
        let curve: Vec<(f32, f32)> = list
            .iter()
            .enumerate()
            .map(|(i, &(_, is_tp))| {
                tp += usize::from(is_tp);
                (
                    tp as f32 / (i + 1) as f32,
                    tp as f32 / num_trajectories as f32,
                )
            })
            .collect();
        let mut highest = curve[curve.len() - 1];
        let mut area = 0.0;
        for &p in curve.iter().rev() {
            if p.0 > highest.0 {
                area += f64::from(highest.0 * (highest.1 - p.1));
                highest = p;
            }
        }
        area + f64::from(highest.1 * highest.0)
    }

    #[test]
    fn no_samples_give_zero() {
        assert_eq!(PrecisionSamples::default().average_precision(), 0.0);
    }

    #[test]
    fn hand_computed_pr_curve() {
        // Three objects; sorted samples 0.9 TP, 0.8 FP, 0.7 TP, 0.6 FP, 0.1 FP.
        // PR points: (1, 1/3), (1/2, 1/3), (2/3, 2/3), (1/2, 2/3), (2/5, 2/3).
        // Envelope: precision 1 up to recall 1/3, then 2/3 up to 2/3: AP = 1/3 + 2/9 = 5/9.
        let s = samples(&[
            &[(0.9, true), (0.6, false)],
            &[(0.8, false), (0.7, true)],
            &[(0.1, false)],
        ]);
        assert_eq!(s.num_trajectories, 3);
        assert!(
            (s.average_precision() - 5.0 / 9.0).abs() < 1e-6,
            "{}",
            s.average_precision()
        );
    }

    #[test]
    fn objects_without_samples_do_not_count_for_recall() {
        let s = samples(&[&[(0.5, true)], &[]]);
        assert_eq!(s.num_trajectories, 1);
        assert!((s.average_precision() - 1.0).abs() < 1e-7);
    }

    #[test]
    fn perfect_ranking_gives_one() {
        let s = samples(&[&[(0.9, true), (0.1, false)], &[(0.8, true), (0.2, false)]]);
        assert!((s.average_precision() - 1.0).abs() < 1e-7);
    }

    #[test]
    fn ties_put_false_positives_first() {
        // One TP and one FP at the same confidence: FP first gives (0, 0), (1/2, 1/2) → AP 1/4.
        let s = samples(&[&[(0.5, true)], &[(0.5, false)]]);
        assert!(
            (s.average_precision() - 0.25).abs() < 1e-7,
            "{}",
            s.average_precision()
        );
        // The same with -0 and +0, which the C++ compares equal.
        let s = samples(&[&[(0.0, true)], &[(-0.0, false)]]);
        assert!((s.average_precision() - 0.25).abs() < 1e-7);
        // The TP strictly above: (1, 1/2), (1/2, 1/2) → AP 1/2.
        let s = samples(&[&[(0.6, true)], &[(0.5, false)]]);
        assert!((s.average_precision() - 0.5).abs() < 1e-7);
    }

    #[test]
    fn counted_walk_matches_the_sample_list() {
        let mut state = 12345u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for _ in 0..50 {
            let mut s = PrecisionSamples::default();
            let mut list = Vec::new();
            let objects = 1 + next() % 20;
            for _ in 0..objects {
                let object: Vec<(f32, bool)> = (0..next() % 4)
                    .map(|_| ((next() % 5) as f32 / 4.0, next() % 3 == 0))
                    .collect();
                list.extend_from_slice(&object);
                s.add_object(&object);
            }
            if list.is_empty() {
                continue;
            }
            let expected = reference_ap(list, s.num_trajectories as usize);
            assert!((s.average_precision() - expected).abs() < 1e-12);
        }
    }

    #[test]
    fn merge_equals_adding_everything_to_one() {
        let a: &[(f32, bool)] = &[(0.9, true), (0.4, false)];
        let b: &[(f32, bool)] = &[(0.4, true)];
        let mut merged = samples(&[a]);
        merged.merge(&samples(&[b]));
        assert_eq!(merged, samples(&[a, b]));
    }
}
