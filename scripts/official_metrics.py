#!/usr/bin/env python3
"""Scores predictions with the official Waymo motion metrics op, to check recoat's `metrics`.

Needs PyPI `waymo-open-dataset-tf-2-12-0==1.6.7` (with TensorFlow 2.12/2.13), e.g. in a venv
outside the repository:

    python3 -m venv /work/venv-waymo
    /work/venv-waymo/bin/pip install waymo-open-dataset-tf-2-12-0==1.6.7

Usage:

    official_metrics.py [--joint] --predictions predictions.jsonl scenarios.tfrecord [more ...]

The predictions file has one JSON object per predicted object:
{"scenario_id": str, "track_id": int, "trajectories": [K][16][2] global (x, y) at 2 Hz for track
steps 15, 20, ..., 90, "probabilities": [K]}; other keys are ignored. With --joint (interaction
predictions, as `recoat predict --joint` writes them) it has one JSON object per scenario:
{"scenario_id": str, "track_ids": [N] ints, "trajectories": [K][N][16][2], "probabilities": [K]},
fed to the op as one group of N agents (prediction_trajectory [B, 1, K, N, 16, 2]), which is
how the op scores joint predictions. Every group must have the same K (and N). Scenarios without
predictions are skipped. All scenarios go to one op call (one batch row each), so the metrics
aggregate over all of them.

Prints JSON {"VEHICLE_5": {"min_ade", "min_fde", "miss_rate", "overlap_rate", "map"}, ...} in the
op's breakdown order; -1 where no object of a type was predicted. (The op does not return soft
mAP.)
"""

import argparse
import collections
import json
import os
import sys

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")

import numpy as np  # noqa: E402
import tensorflow as tf  # noqa: E402
from google.protobuf import text_format  # noqa: E402
from waymo_open_dataset.metrics.ops import py_metrics_ops  # noqa: E402
from waymo_open_dataset.metrics.python import config_util_py  # noqa: E402
from waymo_open_dataset.protos import motion_metrics_pb2, scenario_pb2  # noqa: E402

# GetChallengeConfig() of motion_metrics.cc (unchanged since 2021-03).
CHALLENGE_CONFIG = """
track_steps_per_second: 10
prediction_steps_per_second: 2
track_history_samples: 10
track_future_samples: 80
speed_lower_bound: 1.4
speed_upper_bound: 11.0
speed_scale_lower: 0.5
speed_scale_upper: 1.0
step_configurations { measurement_step: 5 lateral_miss_threshold: 1.0 longitudinal_miss_threshold: 2.0 }
step_configurations { measurement_step: 9 lateral_miss_threshold: 1.8 longitudinal_miss_threshold: 3.6 }
step_configurations { measurement_step: 15 lateral_miss_threshold: 3.0 longitudinal_miss_threshold: 6.0 }
max_predictions: 6
"""

NUM_STEPS = 91
NUM_POINTS = 16
METRIC_NAMES = ["min_ade", "min_fde", "miss_rate", "overlap_rate", "map"]


def read_scenarios(paths):
    for path in paths:
        for record in tf.data.TFRecordDataset(path):
            yield scenario_pb2.Scenario.FromString(record.numpy())


def read_predictions(path, joint):
    """Returns {scenario_id: [(track_ids (N,), trajectories [K,N,16,2], probabilities [K])]}."""
    by_scenario = collections.defaultdict(list)
    with open(path) as f:
        for line_number, line in enumerate(f, 1):
            if not line.strip():
                continue
            p = json.loads(line)
            trajectories = np.asarray(p["trajectories"], dtype=np.float32)
            probabilities = np.asarray(p["probabilities"], dtype=np.float32)
            if joint:
                track_ids = tuple(int(t) for t in p["track_ids"])
            else:
                track_ids = (int(p["track_id"]),)
                trajectories = trajectories[:, None] if trajectories.ndim == 3 else trajectories
            if trajectories.ndim != 4 or trajectories.shape[1:] != (len(track_ids), NUM_POINTS, 2):
                shape = f"[K][{len(track_ids)}][{NUM_POINTS}][2]" if joint else f"[K][{NUM_POINTS}][2]"
                sys.exit(f"{path}:{line_number}: trajectories must be {shape}")
            if probabilities.shape != (trajectories.shape[0],):
                sys.exit(f"{path}:{line_number}: need one probability per trajectory")
            by_scenario[p["scenario_id"]].append((track_ids, trajectories, probabilities))
    return by_scenario


def build_inputs(scenarios, predictions):
    """The op's padded tensors, one batch row per scenario (spec §5 of waymo_motion_metrics.md)."""
    shapes = {t.shape[:2] for groups in predictions.values() for _, t, _ in groups}
    if len(shapes) != 1:
        sys.exit(f"every group needs the same number of trajectories and agents, found {sorted(shapes)}")
    ((k, n),) = shapes
    batch = len(scenarios)
    agents = max(len(s.tracks) for s in scenarios)
    groups = max(len(predictions[s.scenario_id]) for s in scenarios)

    gt = np.zeros([batch, agents, NUM_STEPS, 7], np.float32)
    gt_valid = np.zeros([batch, agents, NUM_STEPS], bool)
    object_type = np.zeros([batch, agents], np.int64)
    object_id = np.zeros([batch, agents], np.int64)
    trajectory = np.zeros([batch, groups, k, n, NUM_POINTS, 2], np.float32)
    score = np.zeros([batch, groups, k], np.float32)
    gt_indices = np.zeros([batch, groups, n], np.int64)
    gt_indices_mask = np.zeros([batch, groups, n], bool)

    for b, scenario in enumerate(scenarios):
        index_of_id = {}
        for a, track in enumerate(scenario.tracks):
            if len(track.states) != NUM_STEPS:
                sys.exit(f"scenario {scenario.scenario_id}: track {track.id} has {len(track.states)} states")
            index_of_id[track.id] = a
            object_type[b, a] = track.object_type
            object_id[b, a] = track.id
            for t, s in enumerate(track.states):
                gt[b, a, t] = [s.center_x, s.center_y, s.length, s.width, s.heading, s.velocity_x, s.velocity_y]
                gt_valid[b, a, t] = s.valid
        for m, (track_ids, trajectories, probabilities) in enumerate(predictions[scenario.scenario_id]):
            for j, track_id in enumerate(track_ids):
                if track_id not in index_of_id:
                    sys.exit(f"scenario {scenario.scenario_id}: no track {track_id}")
                gt_indices[b, m, j] = index_of_id[track_id]
                gt_indices_mask[b, m, j] = True
            trajectory[b, m] = trajectories
            score[b, m] = probabilities
    scenario_ids = np.array([s.scenario_id for s in scenarios], dtype=object)
    return dict(
        prediction_trajectory=trajectory,
        prediction_score=score,
        ground_truth_trajectory=gt,
        ground_truth_is_valid=gt_valid,
        prediction_ground_truth_indices=gt_indices,
        prediction_ground_truth_indices_mask=gt_indices_mask,
        object_type=object_type,
        object_id=object_id,
        scenario_id=scenario_ids,
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--predictions", required=True, help="predictions JSONL")
    parser.add_argument("--joint", action="store_true", help="joint (interaction) predictions, one line per scenario")
    parser.add_argument("scenarios", nargs="+", help="Scenario TFRecord files")
    args = parser.parse_args()

    predictions = read_predictions(args.predictions, args.joint)
    scenarios = [s for s in read_scenarios(args.scenarios) if s.scenario_id in predictions]
    unknown = set(predictions) - {s.scenario_id for s in scenarios}
    if unknown:
        sys.exit(f"predictions for scenarios not in the files: {sorted(unknown)}")

    config = motion_metrics_pb2.MotionMetricsConfig()
    text_format.Parse(CHALLENGE_CONFIG, config)
    outputs = py_metrics_ops.motion_metrics(
        config=config.SerializeToString(), **build_inputs(scenarios, predictions)
    )
    # The op names breakdowns "TYPE_VEHICLE_5"; recoat's report says "VEHICLE_5".
    names = [n.removeprefix("TYPE_") for n in config_util_py.get_breakdown_names_from_motion_config(config)]
    values = [np.asarray(o).tolist() for o in outputs]
    report = {name: {metric: values[i][j] for i, metric in enumerate(METRIC_NAMES)} for j, name in enumerate(names)}
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
