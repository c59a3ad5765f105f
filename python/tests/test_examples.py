"""recoat.examples and recoat.render: rasters against the PNGs of `recoat render` and `recoat
predict --png`, features against the scenario's own states, and the feed's order."""

import json
import shutil

import numpy as np
import pytest
import recoat
from conftest import cli, file_stem, read_png

SCORED = ("vehicle", "pedestrian", "cyclist")


def all_examples(inputs, **options):
    return [e for t in SCORED for e in recoat.examples(inputs, agent_type=t, **options)]


def check_rasters_against_render(inputs, out, limit):
    """Every example's raster (the first `limit`; all with None) equals the PNG `recoat render`
    wrote for its agent, and recoat.render draws the same."""
    cli("render", *inputs, "--out", out)
    scenarios = {s.scenario_id: s for path in inputs for s in recoat.read(path)}
    examples = all_examples(inputs)
    assert len(examples) == len(list(out.glob("*.png"))) > 0
    for e in examples[:limit]:
        png = read_png(out / f"{file_stem(e['scenario_id'])}_{e['track_id']}.png")
        assert e["raster"].shape == (240, 240, 3) and e["raster"].dtype == np.uint8
        np.testing.assert_array_equal(e["raster"], png)
        np.testing.assert_array_equal(recoat.render(scenarios[e["scenario_id"]], e["track_id"]), png)


def test_synthetic_rasters_equal_the_clis_pngs(synth, tmp_path):
    check_rasters_against_render([synth], tmp_path, limit=40)


def test_real_rasters_equal_the_clis_pngs(real_samples, tmp_path):
    check_rasters_against_render(real_samples, tmp_path, limit=None)


def to_local(frame, points):
    x, y, heading = frame
    c, s = np.cos(heading), np.sin(heading)
    dx, dy = points[..., 0] - x, points[..., 1] - y
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def test_features_are_the_scenarios_states_in_the_agents_frame(real_samples):
    scenarios = {s.scenario_id: s for s in recoat.read(real_samples)}
    examples = all_examples(real_samples, raster=False)
    assert len(examples) > 10
    for e in examples:
        s = scenarios[e["scenario_id"]]
        assert "raster" not in e and s.track_ids[e["track_index"]] == e["track_id"]
        states = s.states[e["track_index"]].astype(np.float64)
        now = s.current_time_index
        # The frame is the agent's current position and heading.
        np.testing.assert_allclose(e["frame"], states[now, [0, 1, 6]], atol=1e-3)
        # History: the last 10 steps ending now, positions in the agent's frame.
        past = states[now - 9 : now + 1]
        mask = past[:, 9] > 0
        np.testing.assert_array_equal(e["history_mask"], mask)
        np.testing.assert_allclose(
            e["history"][mask, :2], to_local(e["frame"], past[mask, :2]), atol=2e-3
        )
        np.testing.assert_allclose(e["history"][-1, :2], 0, atol=1e-3)
        # The future at 2 Hz: steps now + 5, now + 10, ..., now + 80.
        future = states[now + 5 : now + 81 : 5]
        np.testing.assert_array_equal(e["future_mask"], future[:, 9] > 0)
        fm = e["future_mask"]
        np.testing.assert_allclose(
            e["future"][fm], to_local(e["frame"], future[fm, :2]), atol=2e-3
        )
        # Neighbours: valid agents within 30 m, nearest first.
        distances = np.hypot(*e["neighbors"][e["neighbor_mask"], -1, :2].T)
        assert np.all(np.diff(distances) >= -1e-4) and np.all(distances <= 30 + 1e-3)
        assert e["neighbors"].shape == (10, 10, 5) and e["paths"].shape == (4, 20, 2)


def test_the_order_does_not_depend_on_the_workers(synth):
    one = list(recoat.examples(synth, agent_type="vehicle", workers=1))
    three = recoat.examples(synth, agent_type="vehicle", workers=3)
    for a, b in zip(one, three, strict=True):
        assert (a["scenario_id"], a["track_id"]) == (b["scenario_id"], b["track_id"])
        np.testing.assert_array_equal(a["raster"], b["raster"])
        np.testing.assert_array_equal(a["neighbors"], b["neighbors"])
    assert three.scenarios == 24


def test_a_pytorch_style_batch_stacks(synth):
    batch = [e for _, e in zip(range(4), recoat.examples(synth, agent_type="vehicle"))]
    stacked = {k: np.stack([e[k] for e in batch]) for k in ("history", "raster", "paths")}
    assert stacked["raster"].shape == (4, 240, 240, 3)
    assert stacked["history"].shape == (4, 10, 5)


def test_corrupt_records_raise_or_are_skipped_and_listed(synth, tmp_path):
    for path in sorted(synth.glob("*.tfrecord-*")):
        shutil.copy(path, tmp_path / path.name)
    bad = sorted(tmp_path.glob("*.tfrecord-*"))[1]
    data = bytearray(bad.read_bytes())
    data[40] ^= 0xFF  # inside the first record's payload
    bad.write_bytes(bytes(data))
    with pytest.raises(recoat.ReadError, match=f"{bad.name}: record 0 \\(byte offset 0\\)"):
        list(recoat.examples(tmp_path, agent_type="vehicle"))
    skipping = recoat.examples(tmp_path, agent_type="vehicle", skip_corrupt=True)
    got = list(skipping)
    clean = list(recoat.examples(synth, agent_type="vehicle"))
    assert len(skipping.corrupt_records) == 1 and "record 0" in skipping.corrupt_records[0]
    assert skipping.scenarios == 23 and 0 < len(got) < len(clean)


def test_bad_arguments_raise_value_errors(synth):
    with pytest.raises(ValueError, match="give vehicle, pedestrian or cyclist"):
        recoat.examples(synth, agent_type="truck")
    [s] = [s for _, s in zip(range(1), recoat.read(synth))]
    with pytest.raises(ValueError, match="no track -5"):
        recoat.render(s, -5)


def test_prediction_pictures_equal_predict_png(synth, tmp_path):
    shard = sorted(synth.glob("*.tfrecord-*"))[0]
    jsonl, pictures = tmp_path / "cv.jsonl", tmp_path / "png"
    cli("predict", shard, "--baseline", "constant-velocity", "--out", jsonl, "--png", pictures)
    scenarios = {s.scenario_id: s for s in recoat.read(shard)}
    predictions = [json.loads(line) for line in jsonl.read_text().splitlines()][:3]
    for p in predictions:
        picture = recoat.render(
            scenarios[p["scenario_id"]],
            p["track_id"],
            trajectories=np.array(p["trajectories"]),
            probabilities=np.array(p["probabilities"]),
        )
        expected = read_png(pictures / f"{file_stem(p['scenario_id'])}_{p['track_id']}.png")
        assert picture.shape == (480, 480, 3)
        np.testing.assert_array_equal(picture, expected)
