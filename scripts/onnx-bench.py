#!/usr/bin/env python3
"""Times ONNX Runtime's Python package on a graph `recoat export` wrote: the network alone.

Usage: onnx-bench.py MODEL.onnx [--batches 8 32] [--runs 10] [--warmup 1] [--threads N]
                     [--result-lines]

Inputs are random in the ranges of recoat's benches (benches/inputs.rs), masks all ones. Prints,
per batch, the median, lowest and highest of --runs timed runs after --warmup untimed ones, in
ms; with --result-lines as `result side=onnxruntime what=predict ...` lines, the format of
scripts/compare-torch.sh's other sides. scripts/compare-engines.sh runs it beside
`cargo bench --bench predict`.
"""

import argparse
import os
import statistics
import time

import numpy as np
import onnxruntime

RANGES = {
    "images": (0.0, 1.0),
    "history": (-10.0, 10.0),
    "neighbors": (-30.0, 30.0),
    "paths": (-80.0, 80.0),
}


def feeds(session, batch, rng):
    out = {}
    for graph_input in session.get_inputs():
        shape = [batch] + list(graph_input.shape[1:])
        if graph_input.name.endswith("mask"):
            out[graph_input.name] = np.ones(shape, dtype=np.float32)
        else:
            low, high = RANGES[graph_input.name]
            out[graph_input.name] = rng.uniform(low, high, shape).astype(np.float32)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--batches", type=int, nargs="+", default=[8, 32])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--threads", type=int, default=0, help="0: ONNX Runtime's default")
    parser.add_argument("--result-lines", action="store_true")
    args = parser.parse_args()
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = args.threads
    session = onnxruntime.InferenceSession(
        args.model, options, providers=["CPUExecutionProvider"]
    )
    rng = np.random.default_rng(0)
    for batch in args.batches:
        inputs = feeds(session, batch, rng)
        for _ in range(args.warmup):
            session.run(None, inputs)
        times = []
        for _ in range(args.runs):
            start = time.perf_counter()
            session.run(None, inputs)
            times.append((time.perf_counter() - start) * 1e3)
        if args.result_lines:
            threads = args.threads or os.cpu_count()
            print(
                f"result side=onnxruntime what=predict batch={batch} "
                f"median_ms={statistics.median(times):.1f} min_ms={min(times):.1f} "
                f"max_ms={max(times):.1f} runs={args.runs} threads={threads}"
            )
            continue
        print(
            f"onnxruntime {onnxruntime.__version__} (Python) batch {batch}: "
            f"median {statistics.median(times):.0f} ms "
            f"(min {min(times):.0f}, max {max(times):.0f}) over {args.runs} runs"
        )


if __name__ == "__main__":
    main()
