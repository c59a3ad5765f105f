"""recoat.motion_metrics and recoat.validate_submission against `recoat eval --json` and
`recoat validate-submission` on the same predictions, marginal and joint."""

import json
import math

import numpy as np
import pytest
import recoat
from conftest import cli, cli_error, cli_json


def assert_same_report(actual, expected, tolerance=1e-9):
    """Every number of the report within `tolerance`, every other value and key equal."""
    if isinstance(expected, dict):
        assert actual.keys() == expected.keys()
        for key in expected:
            assert_same_report(actual[key], expected[key], tolerance)
    elif isinstance(expected, list):
        assert len(actual) == len(expected)
        for a, e in zip(actual, expected):
            assert_same_report(a, e, tolerance)
    elif isinstance(expected, float):
        assert math.isclose(actual, expected, rel_tol=0, abs_tol=tolerance), (actual, expected)
    else:
        assert actual == expected


def numbers(report):
    if isinstance(report, dict):
        return [n for v in report.values() for n in numbers(v)]
    if isinstance(report, list):
        return [n for v in report for n in numbers(v)]
    return [report] if isinstance(report, float) else []


def lines(path):
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def marginal_arrays(records):
    return dict(
        scenario_ids=[r["scenario_id"] for r in records],
        track_ids=np.array([r["track_id"] for r in records]),
        trajectories=np.array([r["trajectories"] for r in records], dtype=np.float64),
        probabilities=np.array([r["probabilities"] for r in records]),
    )


def joint_arrays(records):
    return dict(
        scenario_ids=[r["scenario_id"] for r in records],
        track_ids=np.array([r["track_ids"] for r in records]),
        # Per record: [K modes, 2 agents, 16 points, 2].
        trajectories=np.array([r["trajectories"] for r in records]),
        probabilities=np.array([r["probabilities"] for r in records]),
    )


@pytest.fixture(scope="module")
def cv(synth, tmp_path_factory):
    """Constant-velocity predictions of the synthetic scenarios: JSONL and submission."""
    out = tmp_path_factory.mktemp("cv")
    jsonl, submission = out / "cv.jsonl", out / "cv.bin"
    cli("predict", synth, "--baseline", "constant-velocity", "--out", jsonl, "--submission", submission)
    return jsonl, submission


def test_marginal_metrics_equal_eval_json(synth, cv):
    jsonl, submission = cv
    expected = cli_json("eval", "--scenarios", synth, "--predictions", jsonl, "--json")
    assert len(numbers(expected)) > 50 and any(n > 0 for n in numbers(expected))
    from_arrays = recoat.motion_metrics(synth, **marginal_arrays(lines(jsonl)))
    assert_same_report(from_arrays, expected)
    assert_same_report(recoat.motion_metrics(synth, jsonl=jsonl), expected)
    assert_same_report(recoat.motion_metrics(synth, submission=submission), expected)


def test_the_2021_classifier_equals_the_clis(synth, cv):
    jsonl, _ = cv
    expected = cli_json(
        "eval", "--scenarios", synth, "--predictions", jsonl, "--json", "--classifier", "2021"
    )
    actual = recoat.motion_metrics(synth, classifier="2021", **marginal_arrays(lines(jsonl)))
    assert_same_report(actual, expected)


def test_joint_metrics_equal_eval_joint_json(synth, tmp_path):
    jsonl, submission = tmp_path / "joint.jsonl", tmp_path / "joint.bin"
    cli(
        "predict", synth, "--baseline", "constant-velocity", "--joint",
        "--out", jsonl, "--submission", submission,
    )
    records = lines(jsonl)
    assert len(records) > 0, "the synthetic scenarios have interacting pairs"
    expected = cli_json("eval", "--scenarios", synth, "--predictions", jsonl, "--joint", "--json")
    assert_same_report(recoat.motion_metrics(synth, **joint_arrays(records)), expected)
    assert_same_report(recoat.motion_metrics(synth, submission=submission), expected)
    assert_same_report(recoat.motion_metrics(synth, jsonl=jsonl, joint=True), expected)


def test_real_samples_metrics_equal_eval_json(real_samples, tmp_path):
    jsonl = tmp_path / "cv.jsonl"
    cli("predict", *real_samples, "--baseline", "constant-velocity", "--out", jsonl)
    expected = cli_json("eval", "--scenarios", *real_samples, "--predictions", jsonl, "--json")
    actual = recoat.motion_metrics(real_samples, **marginal_arrays(lines(jsonl)))
    assert_same_report(actual, expected)


def test_predictions_that_do_not_fit_raise_with_every_problem(synth, cv):
    jsonl, _ = cv
    records = lines(jsonl)
    dropped = records[0]["scenario_id"]
    kept = [r for r in records if r["scenario_id"] != dropped]
    with pytest.raises(recoat.InvalidPredictionsError) as raised:
        recoat.motion_metrics(synth, **marginal_arrays(kept))
    assert len(raised.value.problems) == 1 and dropped in raised.value.problems[0]
    # The CLI's message for the same predictions in a file, the file named where the arrays are.
    short = jsonl.with_name("short.jsonl")
    short.write_text("".join(json.dumps(r) + "\n" for r in kept))
    expected = cli_error("eval", "--scenarios", synth, "--predictions", short)
    assert str(raised.value).replace("<arrays>", str(short)).replace("\n", " ") == expected


def test_bad_shapes_and_sources_raise_value_errors(synth, cv):
    jsonl, _ = cv
    arrays = marginal_arrays(lines(jsonl))
    with pytest.raises(ValueError, match=r"trajectories: shape \[.*\], expected \[B, K, T, 2\]"):
        recoat.motion_metrics(synth, **{**arrays, "trajectories": arrays["trajectories"][..., 0]})
    with pytest.raises(ValueError, match="probabilities"):
        recoat.motion_metrics(synth, **{**arrays, "probabilities": arrays["probabilities"][1:]})
    with pytest.raises(ValueError, match="give the predictions"):
        recoat.motion_metrics(synth, jsonl=jsonl, submission=jsonl)
    with pytest.raises(ValueError, match="classifier"):
        recoat.motion_metrics(synth, jsonl=jsonl, classifier="2019")


def test_validate_submission_as_the_cli_does(synth, cv, tmp_path):
    _, submission = cv
    count = recoat.validate_submission(synth, submission)
    assert cli("validate-submission", "--scenarios", synth, submission).strip().endswith(
        f"valid ({count} scenarios)"
    )
    assert count == 24
    one_shard = sorted(synth.glob("*.tfrecord-*"))[0]
    with pytest.raises(recoat.InvalidPredictionsError) as raised:
        recoat.validate_submission(one_shard, submission)
    assert len(raised.value.problems) == 16  # the other two shards' scenarios
    expected = cli_error("validate-submission", "--scenarios", one_shard, submission)
    assert str(raised.value).replace("\n", " ") == expected
