"""What the tests share: the recoat binary they compare against, synthetic data it writes, the
real WOMD samples in ../shared (skipped where absent) and a PNG reader.

The binary is $RECOAT_BIN (an error if set but missing), else target/release/recoat of the
workspace (or of $CARGO_TARGET_DIR); tests that need it skip without it.
"""

import json
import os
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED_WOMD = REPO.parent / "shared" / "data" / "womd"


def _binary():
    if "RECOAT_BIN" in os.environ:
        path = Path(os.environ["RECOAT_BIN"])
        assert path.is_file(), f"RECOAT_BIN={path} does not exist"
        return path
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    path = target / "release" / "recoat"
    return path if path.is_file() else None


BINARY = _binary()


def cli(*args, cwd=None):
    """The stdout of a recoat run that must succeed."""
    if BINARY is None:
        pytest.skip("no recoat binary (build it with `cargo build --release` or set RECOAT_BIN)")
    done = subprocess.run(
        [str(BINARY), *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, "BURN_DEVICE": "flex"},
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def cli_error(*args):
    """The error message (without `error: `) of a recoat run that must fail."""
    if BINARY is None:
        pytest.skip("no recoat binary")
    done = subprocess.run([str(BINARY), *map(str, args)], capture_output=True, text=True)
    assert done.returncode != 0, done.stdout
    line = done.stderr.strip().splitlines()[-1]
    assert line.startswith("error: "), done.stderr
    return line[len("error: ") :]


def cli_json(*args):
    return json.loads(cli(*args))


@pytest.fixture(scope="session")
def synth(tmp_path_factory):
    """24 synthetic scenarios (seed 5) in 3 shards, written by `recoat synth`."""
    out = tmp_path_factory.mktemp("synth")
    cli("synth", "--out", out, "--scenarios", 24, "--seed", 5, "--shards", 3)
    return out


@pytest.fixture(scope="session")
def real_samples():
    """The real WOMD samples of ../shared/data/womd (never part of the repository)."""
    files = sorted(SHARED_WOMD.glob("*.tfrecord"))
    if not files:
        pytest.skip(f"no real WOMD samples in {SHARED_WOMD}")
    return files


def read_png(path):
    """An 8-bit RGB or RGBA PNG as an [H, W, 3] uint8 array, decoded here (not by recoat)."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks, idat = 8, {}, b""
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        if kind == b"IDAT":
            idat += body
        else:
            chunks[kind] = body
        pos += 12 + length
    width, height, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", chunks[b"IHDR"])
    assert depth == 8 and color in (2, 6) and interlace == 0
    channels = 3 if color == 2 else 4
    raw = zlib.decompress(idat)
    stride, rows, previous = width * channels, [], [0] * (width * channels)
    for row in range(height):
        start = row * (stride + 1)
        kind, line = raw[start], raw[start + 1 : start + 1 + stride]
        current = [0] * stride
        for i in range(stride):
            left = current[i - channels] if i >= channels else 0
            up = previous[i]
            up_left = previous[i - channels] if i >= channels else 0
            if kind == 0:
                predictor = 0
            elif kind == 1:
                predictor = left
            elif kind == 2:
                predictor = up
            elif kind == 3:
                predictor = (left + up) // 2
            else:
                p = left + up - up_left
                pa, pb, pc = abs(p - left), abs(p - up), abs(p - up_left)
                predictor = left if pa <= pb and pa <= pc else up if pb <= pc else up_left
            current[i] = (line[i] + predictor) & 255
        rows.append(current)
        previous = current
    out = np.array(rows, dtype=np.uint8)
    return out.reshape(height, width, channels)[..., :3]


def file_stem(scenario_id):
    """recoat's file name of a scenario id (raster::file_stem), for ids under 160 bytes."""
    keep = lambda b: chr(b).isascii() and (chr(b).isalnum() or chr(b) in "-_")
    return "".join(chr(b) if keep(b) else f"%{b:02X}" for b in scenario_id.encode())
