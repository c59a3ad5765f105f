//! The synth tests' sample of generated scenarios, and the geometry they check it with.

use recoat::synth::generate_scenario;
use recoat::womd::{Lane, MapPoint, Scenario};
use std::f64::consts::PI;
use std::sync::OnceLock;

pub const SEED: u64 = 2024;
pub const SAMPLE: usize = 30;

pub fn sample() -> &'static [Scenario] {
    static SAMPLE_SCENARIOS: OnceLock<Vec<Scenario>> = OnceLock::new();
    SAMPLE_SCENARIOS.get_or_init(|| (0..SAMPLE).map(|i| generate_scenario(SEED, i)).collect())
}

pub fn heading_of(from: &MapPoint, to: &MapPoint) -> f64 {
    (to.y - from.y).atan2(to.x - from.x)
}

/// Junction lanes are the ones with both entries and exits (approach lanes start at the map
/// edge, departure lanes end there).
pub fn is_connector(lane: &Lane) -> bool {
    !lane.entry_lanes.is_empty() && !lane.exit_lanes.is_empty()
}

pub fn wrap(angle: f64) -> f64 {
    (angle + PI).rem_euclid(2.0 * PI) - PI
}

pub fn point_segment_distance(p: &MapPoint, a: &MapPoint, b: &MapPoint) -> f64 {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let length2 = dx * dx + dy * dy;
    let t = if length2 > 0.0 {
        (((p.x - a.x) * dx + (p.y - a.y) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.x - a.x - t * dx).hypot(p.y - a.y - t * dy)
}
