"""Shots of a run: frame ranges, cameras, the plan (frame x camera, sorted) and its shards; the limits
a run keeps."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ...strands import HairError
from ..limits import MAX_FRAME


META = "baseline.json"
RESULT_VERSION = 1
THUMB_WIDTH = 240
THUMBS, FAILURES = "thumbs", "failures"     # --out's picture folders
MAX_FRAMES = 100_001        # a run's frames (farm/flamenco/hair_regress.js says the same)
MAX_SHOTS = 1 << 20         # a run's shots (frames x cameras), and so the most shards it splits into
MAX_RESULT_BYTES = 1 << 30  # RESULT.json: at most ~600 bytes a shot (a failure's row with its pictures)
MAX_META_BYTES = 64 << 20   # baseline.json: the shots' names
MAX_SECONDS = 1e9           # a time in a result; more is no run of ours
MAX_CHANNELS = 16           # a baseline holds R, G, B, A (a few more from elsewhere are read and ignored)
EXR_MAGIC = 20000630
EXR_HEADER_BYTES = 1 << 16
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")
_FRAME_TEXT = r"-?[0-9]{1,9}"


@dataclass(frozen=True, order=True)
class Shot:
    camera: str
    frame: int

    @property
    def name(self) -> str:
        """The shot's file stem: the camera's name made safe for files, and the frame."""
        return f"{_UNSAFE.sub('_', self.camera) or '_'}.{self.frame:06d}"


@dataclass(frozen=True)
class Thresholds:
    flip: float = 0.05          # a shot fails above this mean FLIP
    pixel: float = 0.01         # ... or when more than this share of pixels is above `level`
    level: float = 0.1          # per-pixel FLIP level

    def __post_init__(self):
        for name, flag in (("flip", "--threshold"), ("pixel", "--pixel-threshold"), ("level", "--pixel-level")):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise HairError(f"must be finite and >= 0, got {value}", flag)


def _check_frame(frame: int, where: str) -> int:
    if not -MAX_FRAME <= frame <= MAX_FRAME:
        raise HairError(f"frame {frame} is outside Blender's {-MAX_FRAME}..{MAX_FRAME}", where)
    return frame


def frame_range(text: str) -> tuple:
    """``--frames A..B``: (A, B), both within Blender's frames, A <= B, at most a run's frames."""
    match = re.fullmatch(rf"\s*({_FRAME_TEXT})\s*\.\.\s*({_FRAME_TEXT})\s*", text)
    if not match or int(match.group(1)) > int(match.group(2)):
        raise HairError(f"expected A..B with A <= B (frames within {-MAX_FRAME}..{MAX_FRAME}), got {text!r:.80}",
                        "--frames")
    a, b = (_check_frame(int(match.group(i)), "--frames") for i in (1, 2))
    if b - a >= MAX_FRAMES:
        raise HairError(f"{b - a + 1} frames is more than a run's {MAX_FRAMES}", "--frames")
    return a, b


def parse_frames(ranges, singles, default: tuple, source: str = "--frames") -> list:
    """Frames from ``--frames A..B`` (each) and ``--frame N`` (each), sorted and unique; the
    scene's own range (``default``, read from ``source``) when neither is given."""
    frames = set(_check_frame(int(f), "--frame") for f in singles or ())
    for text in ranges or ():
        a, b = frame_range(text)
        frames.update(range(a, b + 1))
        if len(frames) > MAX_FRAMES:
            raise HairError(f"{len(frames)} frames or more in all is more than a run's {MAX_FRAMES}", "--frames")
    if not frames:
        a, b = int(default[0]), int(default[1])
        if b - a >= MAX_FRAMES:
            raise HairError(f"the scene's frames {a}..{b} are more than a run's {MAX_FRAMES}; pick some with --frames",
                            source)
        frames.update(range(a, b + 1))
    return sorted(frames)


def parse_shard(text: str | None) -> tuple:
    if text is None:
        return 1, 1
    match = re.fullmatch(r"\s*([0-9]{1,9})\s*/\s*([0-9]{1,9})\s*", text)
    if not match or not 1 <= int(match.group(1)) <= int(match.group(2)) <= MAX_SHOTS:
        raise HairError(f"expected I/N with 1 <= I <= N <= {MAX_SHOTS}, got {text!r:.80}", "--shard")
    return int(match.group(1)), int(match.group(2))


def plan(frames: list, cameras: list, where: str = "--camera") -> list:
    """Every (camera, frame) shot, sorted: the order shards slice and summaries list."""
    cameras = list(dict.fromkeys(cameras))
    if len(frames) * len(cameras) > MAX_SHOTS:
        raise HairError(f"{len(frames)} frames x {len(cameras)} cameras is more than a run's {MAX_SHOTS} shots",
                        where)
    shots = sorted(Shot(c, f) for c in cameras for f in frames)
    names = {}
    for shot in shots:
        other = names.setdefault(shot.name, shot)
        if other != shot:
            raise HairError(f"cameras {other.camera!r} and {shot.camera!r} give the same file name {shot.name!r}",
                            where)
    return shots


def plan_record(frames: list, cameras: list) -> dict:
    """The plan as a result records it: the cameras, sorted, and the frames as runs [A, B]."""
    runs = []
    for frame in sorted(set(frames)):
        if runs and runs[-1][1] == frame - 1:
            runs[-1][1] = frame
        else:
            runs.append([frame, frame])
    return {"cameras": sorted(set(cameras)), "frames": runs}


def shard(shots: list, index: int, count: int) -> list:
    """The ``index``-th (from 1) of ``count`` slices: every count-th shot from index - 1."""
    return shots[index - 1::count]
