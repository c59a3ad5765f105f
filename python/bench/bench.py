#!/usr/bin/env python3
"""recoat for Python against TensorFlow + protobuf, side by side in one run.

    python python/bench/bench.py [--tf-python PYTHON] [--rounds N] [--tf-example FILE] FILES...

FILES are TFRecords of Scenario protos, --tf-example ones of tf.Examples (read by recoat only).
With this interpreter (where `recoat` is installed) it times, on all the files:

- read: the files to numpy arrays in WOMD's layout (tracks [N, 91, 10] and validity, map
  polylines, signals per step) with `recoat.read`;
- examples: ReCoAt's inputs per agent to predict (features and the 240x240 raster) with
  `recoat.examples`, every type;
- metrics: `recoat.motion_metrics` on 6-mode predictions of every track to predict (the same
  predictions for both sides, written to a JSONL file).

With --tf-python (a venv with `tensorflow==2.13.*` and `waymo-open-dataset-tf-2-12-0==1.6.7`) it
runs itself there for the same work the TensorFlow way: `tf.data.TFRecordDataset`, the
`scenario_pb2.Scenario` protobuf and extraction into the same arrays; and the official metrics op
on the same predictions, fed by `scripts/official_metrics.py`. Each figure is the best of N
rounds (the machine is shared). Prints a Markdown table.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]


def best_of(rounds, work):
    """The fastest of `rounds` runs of `work` (seconds) and its result."""
    best, result = float("inf"), None
    for _ in range(rounds):
        start = time.perf_counter()
        result = work()
        best = min(best, time.perf_counter() - start)
    return best, result


def recoat_side(files, rounds, predictions):
    import recoat

    def read():
        return sum(s.states.shape[0] for s in recoat.read(files))

    def examples():
        return sum(
            1 for t in ("vehicle", "pedestrian", "cyclist") for _ in recoat.examples(files, agent_type=t)
        )

    def metrics():
        return recoat.motion_metrics(files, jsonl=predictions)

    figures = {"scenarios": sum(1 for _ in recoat.read(files))}
    figures["read_s"], figures["tracks"] = best_of(rounds, read)
    figures["examples_s"], figures["examples"] = best_of(rounds, examples)
    figures["metrics_s"], _ = best_of(rounds, metrics)
    return figures


def proto_to_arrays(scenario):
    """The arrays recoat.read gives, from a scenario_pb2.Scenario, the usual Python way."""
    fields = ("center_x", "center_y", "center_z", "length", "width", "height", "heading", "velocity_x", "velocity_y", "valid")
    states = np.array(
        [[[getattr(s, f) for f in fields] for s in track.states] for track in scenario.tracks], dtype=np.float32
    )
    arrays = {
        "states": states,
        "valid": states[..., 9] > 0,
        "track_ids": np.array([t.id for t in scenario.tracks], dtype=np.int32),
        "track_types": np.array([t.object_type for t in scenario.tracks], dtype=np.int32),
        "tracks_to_predict": np.array([r.track_index for r in scenario.tracks_to_predict], dtype=np.int64),
        "objects_of_interest": np.array(list(scenario.objects_of_interest), dtype=np.int32),
    }
    points, offsets, ids, kinds = [], [0], [], []
    for feature in scenario.map_features:
        kind = feature.WhichOneof("feature_data")
        data = getattr(feature, kind)
        if kind == "stop_sign":
            polyline = [data.position]
        else:
            polyline = data.polygon if kind in ("crosswalk", "speed_bump", "driveway") else data.polyline
        points.extend((p.x, p.y, p.z) for p in polyline)
        offsets.append(len(points))
        ids.append(feature.id)
        kinds.append(kind)
    arrays["map_points"] = np.array(points, dtype=np.float32).reshape(-1, 3)
    arrays["map_offsets"] = np.array(offsets, dtype=np.int64)
    arrays["map_ids"] = np.array(ids, dtype=np.int64)
    width = max((len(d.lane_states) for d in scenario.dynamic_map_states), default=0)
    steps = len(scenario.dynamic_map_states)
    lanes, signal_states = np.zeros((steps, width), np.int64), np.zeros((steps, width), np.int32)
    for t, dynamic in enumerate(scenario.dynamic_map_states):
        for k, lane in enumerate(dynamic.lane_states):
            lanes[t, k], signal_states[t, k] = lane.lane, lane.state
    arrays["signal_lanes"], arrays["signal_states"] = lanes, signal_states
    return arrays


def tensorflow_side(files, rounds, predictions):
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    import tensorflow as tf
    from waymo_open_dataset.protos import scenario_pb2

    sys.path.insert(0, str(REPO / "scripts"))
    import official_metrics as official

    def read():
        tracks = 0
        for record in tf.data.TFRecordDataset([str(f) for f in files]):
            arrays = proto_to_arrays(scenario_pb2.Scenario.FromString(record.numpy()))
            tracks += arrays["states"].shape[0]
        return tracks

    def metrics():
        scored = official.read_predictions(predictions, False)
        scenarios = [s for s in official.read_scenarios([str(f) for f in files]) if s.scenario_id in scored]
        config = official.motion_metrics_pb2.MotionMetricsConfig()
        official.text_format.Parse(official.CHALLENGE_CONFIG, config)
        outputs = official.py_metrics_ops.motion_metrics(
            config=config.SerializeToString(), **official.build_inputs(scenarios, scored)
        )
        return [np.asarray(o) for o in outputs]

    figures = {"tensorflow": tf.__version__}
    figures["read_s"], figures["tracks"] = best_of(rounds, read)
    figures["metrics_s"], _ = best_of(rounds, metrics)
    return figures


def write_predictions(files, path):
    """Six modes per track to predict: constant velocity at six speeds, probabilities decreasing."""
    import recoat

    rng = np.random.default_rng(0)
    with open(path, "w") as out:
        for s in recoat.read(files):
            now = s.current_time_index
            for index in s.tracks_to_predict:
                state = s.states[index, now].astype(np.float64)
                if state[9] == 0:
                    continue
                times = np.arange(1, 17) * 0.5
                modes = [
                    state[None, :2] + np.outer(times, state[7:9]) * factor + rng.normal(0, 0.3, (16, 2))
                    for factor in (1.0, 0.8, 1.2, 0.5, 1.5, 0.0)
                ]
                record = {
                    "scenario_id": s.scenario_id,
                    "track_id": int(s.track_ids[index]),
                    "agent_type": ["unset", "vehicle", "pedestrian", "cyclist", "other"][s.track_types[index]],
                    "trajectories": [m.tolist() for m in modes],
                    "probabilities": [0.3, 0.2, 0.2, 0.1, 0.1, 0.1],
                }
                out.write(json.dumps(record) + "\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="TFRecords of Scenario protos")
    parser.add_argument("--tf-example", action="append", default=[], type=Path, help="a tf.Example TFRecord")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--tf-python", help="a Python with tensorflow and waymo-open-dataset")
    parser.add_argument("--side", choices=["recoat", "tensorflow"], help=argparse.SUPPRESS)
    parser.add_argument("--predictions", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.side:
        side = recoat_side if args.side == "recoat" else tensorflow_side
        print(json.dumps(side(args.files, args.rounds, args.predictions)))
        return
    everything = args.files + args.tf_example
    with tempfile.TemporaryDirectory() as tmp:
        predictions, proto_predictions = Path(tmp) / "all.jsonl", Path(tmp) / "protos.jsonl"
        write_predictions(everything, predictions)
        write_predictions(args.files, proto_predictions)
        objects = len(predictions.read_text().splitlines())
        rec = recoat_side(everything, args.rounds, predictions)
        # Both sides on the Scenario-proto files alone, alternating.
        rec_protos = recoat_side(args.files, args.rounds, proto_predictions)
        tf = None
        if args.tf_python:
            command = [args.tf_python, __file__, "--side", "tensorflow", "--rounds", str(args.rounds)]
            command += ["--predictions", str(proto_predictions), *map(str, args.files)]
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                sys.exit(done.stderr)
            tf = json.loads(done.stdout.strip().splitlines()[-1])
    mb = sum(f.stat().st_size for f in everything) / 2**20
    print(
        f"{len(everything)} files, {mb:.1f} MiB, {rec['scenarios']} scenarios, {rec['tracks']} tracks, "
        f"{objects} objects predicted (6 modes); best of {args.rounds} rounds\n"
    )
    print("| what | recoat | TensorFlow + protobuf | ratio |\n|---|---:|---:|---:|")
    n = rec_protos["scenarios"]
    if tf:
        tf_read, tf_metrics = f"{tf['read_s'] * 1e3:.1f} ms", f"{tf['metrics_s'] * 1e3:.1f} ms"
        read_ratio = f"{tf['read_s'] / rec_protos['read_s']:.1f}x"
        metrics_ratio = f"{tf['metrics_s'] / rec_protos['metrics_s']:.1f}x"
    else:
        tf_read = tf_metrics = read_ratio = metrics_ratio = "(no --tf-python)"
    print(f"| read {n} Scenario-proto scenarios to arrays | {rec_protos['read_s'] * 1e3:.1f} ms | {tf_read} | {read_ratio} |")
    print(
        f"| motion metrics of them, from the files | {rec_protos['metrics_s'] * 1e3:.1f} ms | {tf_metrics} "
        f"(official op) | {metrics_ratio} |"
    )
    print(
        f"| read all {rec['scenarios']} scenarios to arrays | {rec['scenarios'] / rec['read_s']:.0f} scenarios/s, "
        f"{mb / rec['read_s']:.0f} MiB/s | | |"
    )
    print(f"| examples with rasters, every type ({rec['examples']}) | {rec['examples'] / rec['examples_s']:.0f} examples/s | | |")
    print(
        f"| motion metrics ({rec['scenarios']} scenarios) | {rec['scenarios'] / rec['metrics_s']:.0f} scenarios/s, "
        f"{objects / rec['metrics_s']:.0f} objects/s | | |"
    )
    if tf:
        print(f"\nTensorFlow {tf['tensorflow']}.")


if __name__ == "__main__":
    main()
