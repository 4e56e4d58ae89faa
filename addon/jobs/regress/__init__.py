"""Regression renders for pipelines (``hair_preview regress`` / ``regress-merge``), the part
without bpy: the shots of a run (frame x camera, sorted, so shards are deterministic slices),
the baselines (one EXR per shot and ``baseline.json`` saying what rendered them), the
verdict per shot (addon.metrics: mean FLIP, and the share of pixels above a FLIP level), and
what a run writes -- RESULT.json, JUnit XML, an HTML summary with thumbnails, failures first,
and per failure its FLIP map and a side-by-side (baseline | new | error). Both results name the
FLIP that judged (``flip_implementation``: flip-evaluator or the numpy one, addon.metrics).

A run renders through blender/cli_verbs.regress_blend; shards run anywhere and
``merge`` joins their RESULT.json files into the one summary a single run would give.

Every file read here is hostile until checked (files/safe_input.py): baseline.json and
RESULT.json are read from regular files only, size-capped, and validated field by field
(types, ranges, each shot's name the one its camera and frame give) before anything is written;
a baseline EXR's header is read before its pixels, so a file that claims a frame larger than
this run's renders costs nothing. A merge takes only results that form one split: each shard
once, of one count, one plan (frames x cameras), baselines and thresholds, each holding exactly
its slice of the plan."""
from __future__ import annotations

from ...strands import HairError
from .plan import (EXR_HEADER_BYTES, EXR_MAGIC, FAILURES, MAX_CHANNELS, MAX_FRAMES, MAX_META_BYTES,
                   MAX_RESULT_BYTES, MAX_SECONDS, MAX_SHOTS, META, RESULT_VERSION, Shot, THUMBS, THUMB_WIDTH,
                   Thresholds, frame_range, parse_frames, parse_shard, plan, plan_record, shard)
from .baselines import (BaselineWriter, baseline_path, check_apart, check_baseline_folder,
                        check_baseline_targets, check_tier, exr_header, missing_baselines, read_baseline,
                        read_meta)
from .verdict import exit_status, judge, shot_pictures, thumbnail
from .outputs import judged_by, junit, summary_html, write_outputs
from .merge import check_plan, check_result, merge, merge_files, merged_flip, planned, read_result

__all__ = ['HairError', 'EXR_HEADER_BYTES', 'EXR_MAGIC', 'FAILURES', 'MAX_CHANNELS', 'MAX_FRAMES',
           'MAX_META_BYTES', 'MAX_RESULT_BYTES', 'MAX_SECONDS', 'MAX_SHOTS', 'META', 'RESULT_VERSION',
           'Shot', 'THUMBS', 'THUMB_WIDTH', 'Thresholds', 'frame_range', 'parse_frames', 'parse_shard',
           'plan', 'plan_record', 'shard', 'BaselineWriter', 'baseline_path', 'check_apart',
           'check_baseline_folder', 'check_baseline_targets', 'check_tier', 'exr_header',
           'missing_baselines', 'read_baseline', 'read_meta', 'exit_status', 'judge', 'shot_pictures',
           'thumbnail', 'judged_by', 'junit', 'summary_html', 'write_outputs', 'check_plan', 'check_result',
           'merge', 'merge_files', 'merged_flip', 'planned', 'read_result']
