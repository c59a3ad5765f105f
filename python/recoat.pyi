"""recoat for Python: the Waymo Open Motion Dataset without TensorFlow.

Reads WOMD TFRecords (Scenario protos or tf.Examples) into numpy arrays, builds ReCoAt's model
inputs per agent, computes the official motion metrics (marginal and joint) and draws the rasters,
all in Rust with the GIL released. Errors are `RecoatError`s carrying the recoat CLI's messages.
"""

import os
from typing import Iterable, Iterator, Literal, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

Paths = Union[str, os.PathLike[str], Sequence[Union[str, os.PathLike[str]]]]
"""TFRecord files, directories (every file in them) or glob patterns; one or a sequence."""

STATE_FIELDS: list[str]
"""The fields of `Scenario.states[..., k]`: center_x, center_y, center_z, length, width, height,
heading, velocity_x, velocity_y, valid (the Scenario proto's ObjectState, in its order)."""

MAP_KINDS: list[str]
"""The names of the `Scenario.map_kinds` codes: lane, road_line, road_edge, stop_sign,
crosswalk, speed_bump, driveway."""

class RecoatError(Exception):
    """Base of recoat's errors; the message is the one the recoat CLI prints."""

class ReadError(RecoatError):
    """A WOMD input that cannot be read: a missing file, not a TFRecord, a corrupt record."""

    path: str | None
    """The file."""
    record: int | None
    """The index of the bad record in the file (0-based), where a record is at fault."""
    offset: int | None
    """The byte offset of the bad record in the file."""

class InvalidPredictionsError(RecoatError):
    """Predictions or a submission that do not fit the scenarios (nothing was scored)."""

    problems: list[str]
    """Every problem found, one per line of the message."""

class Scenario:
    """One WOMD scenario as numpy arrays in WOMD's own layout. N tracks, T steps (91 in WOMD,
    10 Hz), F map features, P map points, S signal slots per step."""

    scenario_id: str
    path: str
    """The file it was read from."""
    record: int
    """Its record index in that file."""
    current_time_index: int
    """The current step (10 in WOMD): history up to it, the future to predict after it."""
    sdc_track_index: int
    """The track of the autonomous vehicle."""
    timestamps_seconds: npt.NDArray[np.float64]
    """[T]"""
    track_ids: npt.NDArray[np.int32]
    """[N]"""
    track_types: npt.NDArray[np.int32]
    """[N] WOMD ObjectType: 0 unset, 1 vehicle, 2 pedestrian, 3 cyclist, 4 other."""
    states: npt.NDArray[np.float32]
    """[N, T, 10], the fields of STATE_FIELDS; invalid states as stored (mostly zeros)."""
    valid: npt.NDArray[np.bool_]
    """[N, T] whether each state is valid."""
    tracks_to_predict: npt.NDArray[np.int64]
    """[M] track indices (into the track axis) of the tracks to predict."""
    tracks_to_predict_difficulty: npt.NDArray[np.int32]
    """[M] each one's difficulty level."""
    objects_of_interest: npt.NDArray[np.int32]
    """Track ids (not indices) of the objects of interest: an interacting pair, if two."""
    map_ids: npt.NDArray[np.int64]
    """[F] map feature ids, listed by kind: lanes, road lines, road edges, stop signs,
    crosswalks, speed bumps, driveways."""
    map_kinds: npt.NDArray[np.uint8]
    """[F] index into MAP_KINDS."""
    map_types: npt.NDArray[np.int32]
    """[F] the feature's own type: LaneType, RoadLineType or RoadEdgeType; 0 for the others."""
    map_points: npt.NDArray[np.float32]
    """[P, 3] x, y, z of every polyline (a polygon for crosswalks, speed bumps and driveways,
    the position for a stop sign)."""
    map_offsets: npt.NDArray[np.int64]
    """[F + 1] feature f's points are map_points[map_offsets[f]:map_offsets[f + 1]]."""
    signal_lanes: npt.NDArray[np.int64]
    """[T, S] lane id of each signal at each step."""
    signal_states: npt.NDArray[np.int32]
    """[T, S] TrafficSignalLaneState.State: 0 unknown, 1-3 arrow stop/caution/go, 4-6
    stop/caution/go, 7-8 flashing stop/caution."""
    signal_stop_points: npt.NDArray[np.float32]
    """[T, S, 3] each signal's stop point."""
    signal_valid: npt.NDArray[np.bool_]
    """[T, S] which slots hold a signal (steps have different numbers of them)."""

class ScenarioIterator(Iterator[Scenario]):
    def __iter__(self) -> ScenarioIterator: ...
    def __next__(self) -> Scenario: ...

def read(inputs: Paths) -> ScenarioIterator:
    """The scenarios of TFRecord files of Scenario protos or of tf.Examples (told apart per
    record), in file and record order, each decoded when asked for.

    Raises ReadError naming the file, record and byte offset of a corrupt record, when the
    iteration reaches it."""

class Example(TypedDict, total=False):
    """ReCoAt's inputs and targets for one agent, in its frame (origin at its current position,
    +x along its heading)."""

    scenario_id: str
    track_id: int
    track_index: int
    agent_type: str
    frame: npt.NDArray[np.float64]
    """[3] the frame in global coordinates: x, y, heading."""
    history: npt.NDArray[np.float32]
    """[10, 5] the last 1 s at 10 Hz ending at the current step: x, y, vx, vy, heading."""
    history_mask: npt.NDArray[np.bool_]
    """[10]"""
    neighbors: npt.NDArray[np.float32]
    """[10, 10, 5] the nearest 10 agents within 30 m, nearest first, each like history."""
    neighbor_mask: npt.NDArray[np.bool_]
    """[10] which neighbour slots hold an agent."""
    neighbor_step_mask: npt.NDArray[np.bool_]
    """[10, 10] per neighbour and step, whether its state is valid."""
    paths: npt.NDArray[np.float32]
    """[4, 20, 2] candidate centrelines ahead (vehicles), points 5 m apart."""
    path_mask: npt.NDArray[np.bool_]
    """[4]"""
    future: npt.NDArray[np.float32]
    """[16, 2] ground-truth positions at 2 Hz over 8 s (the training target)."""
    future_mask: npt.NDArray[np.bool_]
    """[16]"""
    current_speed: float
    raster: npt.NDArray[np.uint8]
    """[240, 240, 3] the paper's bird's-eye-view raster (absent with raster=False)."""

class ExampleIterator(Iterator[Example]):
    scenarios: int
    """Scenarios read so far."""
    skipped_agents: int
    """Agents to predict of the type that got no example (no valid current state)."""
    corrupt_records: list[str]
    """The corrupt records skipped with skip_corrupt=True, each naming file, record, offset."""
    def __iter__(self) -> ExampleIterator: ...
    def __next__(self) -> Example: ...

def examples(
    inputs: Paths,
    *,
    agent_type: Literal["vehicle", "pedestrian", "cyclist"],
    raster: bool = True,
    workers: int = 0,
    skip_corrupt: bool = False,
) -> ExampleIterator:
    """ReCoAt's examples of the agents to predict of one type, built as the trainer builds
    them: by `workers` threads (0: one per core), one file each at a time, in an order that does
    not depend on their number. Ready for a PyTorch IterableDataset (the default collate
    stacks the arrays).

    A corrupt record raises ReadError, or is skipped and listed in corrupt_records with
    skip_corrupt=True."""

def motion_metrics(
    scenarios: Paths,
    *,
    scenario_ids: Iterable[str] | None = None,
    track_ids: npt.ArrayLike | None = None,
    trajectories: npt.ArrayLike | None = None,
    probabilities: npt.ArrayLike | None = None,
    submission: str | os.PathLike[str] | None = None,
    jsonl: str | os.PathLike[str] | None = None,
    joint: bool = False,
    classifier: Literal["current", "2021"] = "current",
) -> dict:
    """The Waymo motion metrics of predictions against the scenarios' ground truth: the dict
    `recoat eval --json` prints (minADE, minFDE, miss rate, overlap rate, mAP and soft mAP per
    type and horizon, and their averages).

    The predictions come as arrays, B rows:
      - per agent: scenario_ids [B], track_ids [B], trajectories [B, K, 16, 2] (global x, y at
        2 Hz over 8 s), probabilities [B, K];
      - joint (the interacting pair of each scenario): scenario_ids [B], track_ids [B, 2],
        trajectories [B, K, 2, 16, 2], probabilities [B, K];
    or as a MotionChallengeSubmission proto (or its .tar.gz), or a JSONL file of `recoat
    predict`. Joint predictions are told by their shape or the submission's type; joint=True
    asks for them (as `recoat eval --joint`).

    Every scenario must be predicted and every prediction checked as the server checks a
    submission: InvalidPredictionsError lists what does not fit."""

def validate_submission(scenarios: Paths, submission: str | os.PathLike[str]) -> int:
    """Checks a submission against the scenarios as the Waymo server does; returns the number of
    scenarios it holds, raises InvalidPredictionsError with every problem."""

def render(
    scenario: Scenario,
    track_id: int,
    *,
    trajectories: npt.ArrayLike | None = None,
    probabilities: npt.ArrayLike | None = None,
) -> npt.NDArray[np.uint8]:
    """The raster of a track valid at the current step, [240, 240, 3], as `recoat render` draws
    it; with predictions (trajectories [K, T, 2] in global coordinates, probabilities [K]),
    their picture as `recoat predict --png` draws it, [480, 480, 3]."""
