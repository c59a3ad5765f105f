//! WOMD's clock, which the motion challenge fixes: every scenario is 9.1 s of tracks at 10 Hz,
//! 1 s of history, the current step and 8 s of future, and a prediction is 16 points at 2 Hz
//! over that future (the challenge's `MotionMetricsConfig`: `track_steps_per_second`,
//! `prediction_steps_per_second`, `track_history_samples`, `track_future_samples`).

/// States per track: 10 history, the current one and 80 future (9.1 s at 10 Hz).
pub const TRACK_STEPS: usize = 91;

/// The current (last observed) step: `track_history_samples`, 1 s of history at 10 Hz.
pub const CURRENT_STEP: usize = 10;

/// Seconds per track step (10 Hz).
pub const STEP_SECONDS: f64 = 0.1;

/// Points per predicted trajectory: 8 s at 2 Hz, for track steps 15, 20, …, 90.
pub const PREDICTION_POINTS: usize = 16;

/// Track steps (10 Hz) per prediction point (2 Hz): point `k` is step
/// `CURRENT_STEP + (k + 1) * STEPS_PER_POINT`.
pub const STEPS_PER_POINT: usize = 5;

// The prediction's last point is the track's last state.
const _: () = assert!(CURRENT_STEP + PREDICTION_POINTS * STEPS_PER_POINT == TRACK_STEPS - 1);
