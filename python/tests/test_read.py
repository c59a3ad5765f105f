"""recoat.read: the arrays against `recoat inspect --json`, their layout, corrupt input, and
memory over many reads."""

import resource
import shutil
import struct

import numpy as np
import pytest
import recoat
from conftest import cli_error, cli_json

TYPES = {1: "vehicle", 2: "pedestrian", 3: "cyclist"}


def type_counts(types):
    counts = {name: int(np.sum(types == code)) for code, name in TYPES.items()}
    counts["other"] = int(len(types) - sum(counts.values()))
    return counts


def summary(s):
    """What `recoat inspect --json` reports of a scenario, computed from the arrays alone."""
    predicted = s.track_types[s.tracks_to_predict]
    kinds = {name: int(np.sum(s.map_kinds == k)) for k, name in enumerate(recoat.MAP_KINDS)}
    # Valid states with a field that is not finite in f32 (x, y, length, width, heading, vx, vy).
    fields = s.states[..., [0, 1, 3, 4, 6, 7, 8]]
    non_finite = s.valid & ~np.isfinite(fields).all(axis=-1)
    return {
        "id": s.scenario_id,
        "num_steps": s.states.shape[1],
        "current_time_index": s.current_time_index,
        "tracks": type_counts(s.track_types),
        "tracks_to_predict": len(s.tracks_to_predict),
        "tracks_to_predict_by_type": type_counts(predicted),
        "map_features": kinds,
        "steps_with_signals": int(s.signal_valid.any(axis=1).sum()),
        "non_finite_valid_states": int(non_finite.sum()),
    }


def check_layout(s):
    n, t, fields = s.states.shape
    assert fields == len(recoat.STATE_FIELDS) == 10
    assert s.valid.shape == (n, t) and s.track_ids.shape == s.track_types.shape == (n,)
    np.testing.assert_array_equal(s.states[..., 9], s.valid.astype(np.float32))
    assert s.timestamps_seconds.shape == (t,)
    assert np.all((0 <= s.tracks_to_predict) & (s.tracks_to_predict < n))
    assert s.tracks_to_predict_difficulty.shape == s.tracks_to_predict.shape
    assert set(s.objects_of_interest) <= set(s.track_ids)
    assert s.map_offsets[0] == 0 and s.map_offsets[-1] == len(s.map_points)
    assert np.all(np.diff(s.map_offsets) >= 1)
    assert s.map_ids.shape == s.map_kinds.shape == s.map_types.shape == (len(s.map_offsets) - 1,)
    assert s.signal_lanes.shape == s.signal_states.shape == s.signal_valid.shape
    assert s.signal_stop_points.shape == s.signal_lanes.shape + (3,)


def test_real_samples_read_as_inspect_counts_them(real_samples):
    for path in real_samples:
        expected = cli_json("inspect", "--json", path)["scenarios"]
        scenarios = list(recoat.read(path))
        assert [summary(s) for s in scenarios] == expected, path.name
        for s in scenarios:
            check_layout(s)
            assert s.path == str(path)


def test_the_real_scenario_has_its_known_contents(real_samples):
    [s] = recoat.read(next(p for p in real_samples if p.name == "motion_data_one_scenario.tfrecord"))
    # See ../shared/data/womd/README.md: 83 tracks, 3 to predict, 301 map features, signals at
    # every one of the 91 steps.
    assert s.states.shape == (83, 91, 10)
    assert len(s.tracks_to_predict) == 3 and len(s.map_ids) == 301
    assert s.signal_valid.any(axis=1).all()
    np.testing.assert_allclose(np.diff(s.timestamps_seconds), 0.1, atol=1e-3)
    # The autonomous vehicle is valid at the current step and moves at a plausible speed.
    sdc = s.states[s.sdc_track_index, s.current_time_index]
    assert sdc[9] == 1 and 0 <= np.hypot(sdc[7], sdc[8]) < 40


def test_globs_and_lists_read_every_file_in_order(synth):
    shards = sorted(synth.glob("*.tfrecord-*"))
    assert len(shards) == 3
    by_list = [s.scenario_id for s in recoat.read(shards)]
    by_glob = [s.scenario_id for s in recoat.read(str(synth / "*.tfrecord-*"))]
    by_dir = [s.scenario_id for s in recoat.read(synth)]
    expected = [s["id"] for s in cli_json("inspect", "--json", *shards)["scenarios"]]
    assert by_list == by_glob == by_dir == expected and len(expected) == 24


def test_synthetic_scenarios_read_as_inspect_counts_them(synth):
    expected = cli_json("inspect", "--json", synth)["scenarios"]
    scenarios = list(recoat.read(synth))
    assert [summary(s) for s in scenarios] == expected
    for s in scenarios:
        check_layout(s)


def records(path):
    """(offset, payload length) of each TFRecord record."""
    data, pos, found = path.read_bytes(), 0, []
    while pos < len(data):
        (length,) = struct.unpack("<Q", data[pos : pos + 8])
        found.append((pos, length))
        pos += 8 + 4 + length + 4
    return found


def test_a_corrupt_record_raises_the_clis_error_naming_file_record_and_offset(synth, tmp_path):
    bad = tmp_path / "bad.tfrecord"
    shutil.copy(sorted(synth.glob("*.tfrecord-*"))[0], bad)
    offset, length = records(bad)[2]
    data = bytearray(bad.read_bytes())
    data[offset + 12 + length // 2] ^= 0xFF
    bad.write_bytes(bytes(data))
    iterator = recoat.read(bad)
    assert len([next(iterator), next(iterator)]) == 2
    with pytest.raises(recoat.ReadError) as raised:
        next(iterator)
    message = str(raised.value)
    assert message == cli_error("inspect", bad)
    assert f"record 2 (byte offset {offset})" in message and "CRC" in message
    assert (raised.value.path, raised.value.record, raised.value.offset) == (str(bad), 2, offset)
    assert isinstance(raised.value, recoat.RecoatError)


def test_not_a_tfrecord_and_missing_files_raise_with_the_clis_message(tmp_path):
    text = tmp_path / "notes.tfrecord"
    text.write_text("these are notes, not records\n" * 10)
    with pytest.raises(recoat.ReadError) as raised:
        list(recoat.read(text))
    assert str(raised.value) == cli_error("inspect", text)
    assert "recoat reads TFRecord files of WOMD Scenario protos" in str(raised.value)
    assert raised.value.record == 0
    missing = tmp_path / "absent.tfrecord"
    with pytest.raises(recoat.ReadError, match="no such file") as raised:
        recoat.read(missing)
    assert raised.value.path == str(missing) and raised.value.record is None
    with pytest.raises(ValueError, match="no input files"):
        recoat.read([])


def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def test_a_thousand_reads_keep_memory_flat(synth):
    path = sorted(synth.glob("*.tfrecord-*"))[0]
    for _ in range(50):  # warm up the allocators
        for s in recoat.read(path):
            s.states.sum()
    before = rss_mb()
    kept = 0
    for _ in range(1000):
        iterator = recoat.read(path)
        s = next(iterator)  # a half-read file's iterator is dropped too
        kept += s.states.shape[0]
    grown = rss_mb() - before
    # One scenario's arrays are about 0.5 MB: a leak of them would grow by hundreds of MB.
    assert kept > 0 and grown < 16, f"RSS grew by {grown:.1f} MB over 1,000 reads"
