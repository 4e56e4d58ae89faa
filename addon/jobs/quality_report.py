"""Error against run time for one scene (``hair_preview report``): a reference frame, every
quality knob swept alone from the scene's settings, and the level of detail over camera
distances, each configuration timed and compared with the reference (addon.metrics).

The reference is this renderer at its most exact: supersampled S x S; linked lists sorting
MAX_SORTED_FRAGMENTS, none lost, each of those shaded with the full PCF kernel (deferred: any
fragment past them takes one shadow tap -- 0.001-0.003 FLIP from shading all at build, at an
eighth of its time at 4x4); the widest PCF kernel over the same part of the light's view as
the scene's kernel (how soft the shadows are is the look; the taps are how exactly it is
sampled); strands always (no volume); AO (when the scene has it) from a 512^3 grid. The
shadow map keeps the scene's size: the approximated deep shadow counts the strands in front
of a point from the first depth in its texel, an estimate made for texels wider than the
strand spacing, so a larger map is not nearer the truth but another estimate (measured: 4096
against 2048 texels moves the ponytail's frame by FLIP 0.1). How converged it is: the FLIP
between it and the frame one step short on each knob (half the supersampling, half the sorted
fragments, one tap fewer across the kernel), and the map doubled, reported beside it as the
shadow estimate's spread. Writes ``report.json`` (``flip_implementation`` names the FLIP that
scored it: flip-evaluator or the numpy one); page.py draws the plot and the page from it.
No bpy: the CLI and the Blender verb hand it the hair, view, lights and settings."""
from __future__ import annotations

import math
import platform
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Callable, Optional

import numpy as np

from ..metrics import downsample, flip_implementation, image_error
from ..render import HairObject, Renderer, View, techniques
from ..gpu.gl_context import as_gpu_context
from ..render.passes.volume_raymarch import screen_rect
from ..render.settings import MAX_SORTED_FRAGMENTS, Settings

DISTANCES = (1.5, 3.0, 6.0, 12.0, 24.0, 48.0)  # camera distance in bounding radii (the LoD sweep)
QUICK_DISTANCES = (3.0, 12.0)
SUPERSAMPLE, QUICK_SUPERSAMPLE = 4, 2


@dataclass
class ReportScene:
    """What a report renders: the hair (HairObjects), the camera, the lights, the settings the
    scene's frames use, a name for the page, and the scene's meshes (render.meshes.SceneMesh,
    versioned: every frame of the report draws them with the hair)."""

    name: str
    hair: list
    view: View
    lights: list
    settings: Settings
    meshes: tuple = ()


@dataclass(frozen=True)
class Config:
    knob: str                 # the knob swept ("default", "lod", a Settings field ...)
    label: str                # its value as the table shows it
    changes: dict = field(default_factory=dict)
    distance: Optional[float] = None    # radii, the LoD sweep only


def knob_sweep(settings: Settings, quick: bool) -> list:
    """Each knob alone from ``settings``: the OIT techniques and their own knobs, coverage
    AA, the shadow map and its kernel, deferred shading, the volume grid and stride, and the
    viewport's navigation mode."""
    def each(knob, values, fmt=str):
        return [Config(knob, fmt(v), {knob: v}) for v in values if v != getattr(settings, knob)]
    configs = [Config("default", "scene settings")]
    configs += [Config("oit_technique", t, {"oit_technique": t}) for t in techniques.names()
                if t != settings.oit_technique]
    configs += [Config(*knob) for t in techniques.REGISTRY.values() for knob in t.sweep(settings, quick)]
    configs += [Config("coverage_aa", "off", {"coverage_aa": False})] + each("aa_pad_px", (0.0, 1.0))
    configs += each("shadow_map_size", (256,) if quick else (256, 512, 2048))
    configs += each("pcf_radius", (0,) if quick else (0, 1, 3))
    configs += [Config("deferred_shading", "shaded at build", {"deferred_shading": False})]
    configs += [Config("volume_resolution", f"volume {r}³", {"lod": "volume", "volume_resolution": r})
                for r in ((64,) if quick else (32, 64, 128, 256))]
    configs += [Config("volume_strand_stride", f"volume, every {k}th strand",
                       {"lod": "volume", "volume_strand_stride": k}) for k in ((4,) if quick else (1, 4, 16))]
    configs += [Config("navigation", "navigation mode", {"opaque": True, "coverage_aa": False,
                                                         "hold_volume_grids": True})]
    if not settings.ambient_occlusion:
        configs += [Config("ambient_occlusion", "on", {"ambient_occlusion": True})]
    configs += [Config("keep_outputs", "kept outputs redrawn", {"keep_outputs": False})]
    return configs


LEFT_OUT_FORCED = {"keep_outputs": {"keep_outputs": False}, "ambient_occlusion": {"ambient_occlusion": True}}


def left_out(rows: list, measure: "Measurer", scene: ReportScene, hair: list) -> dict:
    """The leave-out rule, measured: the passes the scene's frame left out, with the graph's
    reasons, and the time that saved against forcing them -- the kept ones (shadow maps,
    grids) against ``keep_outputs=False``, AO against turning it on -- each timed in turns
    with the scene's own frame (Measurer.paired), so both see the same machine."""
    default = next(r for r in rows if r["knob"] == "default")
    saved = {}
    for knob, changes in LEFT_OUT_FORCED.items():
        if knob == "ambient_occlusion" and scene.settings.ambient_occlusion:
            continue
        (wall, gpu_ms), (forced_wall, forced_gpu) = measure.paired(
            hair, scene.view, scene.lights, scene.settings, scene.settings.replace(**changes))
        saved[knob] = {"wall_ms": round(wall, 3), "forced_wall_ms": round(forced_wall, 3),
                       "saved_wall_ms": round(forced_wall - wall, 3), "gpu_ms": round(gpu_ms, 3),
                       "forced_gpu_ms": round(forced_gpu, 3), "saved_gpu_ms": round(forced_gpu - gpu_ms, 3)}
    return {"passes": default["left_out"], "saved": saved}


THIN_STEPS, QUICK_THIN_STEPS = (4.0, 8.0, 16.0), (4.0, 16.0)   # lod_strands_per_px the thinned tier is tried at


def thinned_label(per_px: float) -> str:
    return f"thinned {per_px:g}/px"


OIT_PEERS = ("lists", "shortcut")   # the transparency techniques that draw the same look (opaque does not)


def lod_sweep(quick: bool, technique: str = "lists") -> list:
    """Per distance: every strand, then by the other transparency techniques, the thinned tier
    at each share rule, the volume, and auto."""
    out = []
    for distance in (QUICK_DISTANCES if quick else DISTANCES):
        out.append(Config("lod", "raster", {"lod": "raster"}, distance))
        out += [Config("oit_technique_by_size", peer, {"lod": "raster", "oit_technique": peer}, distance)
                for peer in OIT_PEERS if peer != technique]
        out += [Config("lod", thinned_label(k), {"lod": "thinned", "lod_strands_per_px": k}, distance)
                for k in (QUICK_THIN_STEPS if quick else THIN_STEPS)]
        out += [Config("lod", lod, {"lod": lod}, distance) for lod in ("volume", "auto")]
    return out


REFERENCE_PCF = 4


def same_kernel(settings: Settings, map_size: int, radius: int) -> dict:
    """The PCF radius and stride that reach as far across the light's tile at ``map_size``
    texels as ``settings``' kernel does at its own size (no kernel stays none)."""
    reach = settings.pcf_radius * settings.pcf_stride / max(settings.shadow_map_size, 1)
    if reach <= 0.0 or radius <= 0:
        return {"shadow_map_size": map_size, "pcf_radius": 0}
    return {"shadow_map_size": map_size, "pcf_radius": radius, "pcf_stride": reach * map_size / radius}


def reference_settings(settings: Settings, gpu) -> Settings:
    return settings.replace(lod="raster", oit_technique=techniques.reference().name, sorted_fragments=MAX_SORTED_FRAGMENTS,
                            deferred_shading=True,
                            ao_resolution=512 if settings.ambient_occlusion else settings.ao_resolution,
                            **same_kernel(settings, settings.shadow_map_size, REFERENCE_PCF))


def at_distance(view: View, hair: list, radii: float) -> View:
    """The same camera direction and lens, its eye ``radii`` bounding radii from the hair's
    centre (the near and far planes around the hair)."""
    boxes = np.array([h.strands.bbox() for h in hair], np.float64)
    lo, hi = boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)
    centre, radius = (lo + hi) / 2.0, max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-9)
    fov = math.degrees(2.0 * math.atan(1.0 / max(abs(float(view.projection[1, 1])), 1e-9)))
    distance = radii * radius
    up = view.camera_to_world[:3, 1]
    return View.look_at(centre - view.forward * distance, centre, up, fov, view.width, view.height,
                        near=max(distance - 1.5 * radius, distance * 1e-3), far=distance + 1.5 * radius)


def scaled(view: View, factor: int) -> View:
    """The view with ``factor`` times the pixels per side (same camera)."""
    return View(view.view_matrix, view.projection, view.width * factor, view.height * factor)


class Measurer:
    """One renderer per configuration (its warm-up frame builds what a kept renderer keeps),
    then the best of ``repeat`` timed frames: wall clock and the GPU timer sum."""

    def __init__(self, gpu, repeat: int, meshes=()):
        self.gpu, self.repeat, self.meshes = gpu, max(int(repeat), 1), tuple(meshes)

    def frame(self, hair, view, lights, settings):
        renderer = Renderer(self.gpu)
        try:
            renderer.render(hair, view, lights, settings, meshes=self.meshes)
            wall, gpu_ms = math.inf, math.inf
            for _ in range(self.repeat):
                start = time.perf_counter()
                drawn = renderer.render(hair, view, lights, settings, meshes=self.meshes)
                wall = min(wall, (time.perf_counter() - start) * 1e3)
                gpu_ms = min(gpu_ms, float(drawn.report["total_gpu_ms"]))
            final = renderer.render(hair, view, lights, settings, read=("color",), meshes=self.meshes)
        finally:
            renderer.release()
        return final, wall, gpu_ms

    def paired(self, hair, view, lights, a: Settings, b: Settings) -> tuple:
        """((wall, GPU ms) of ``a``, the same of ``b``): warm renderers of both, their frames
        timed in turns (a b a b ...), the best of each (a load that comes and goes hits both)."""
        renderers = [Renderer(self.gpu), Renderer(self.gpu)]
        best = [[math.inf, math.inf], [math.inf, math.inf]]
        try:
            for renderer, settings in zip(renderers, (a, b)):
                renderer.render(hair, view, lights, settings, meshes=self.meshes)
            for _ in range(max(self.repeat, 2)):
                for i, (renderer, settings) in enumerate(zip(renderers, (a, b))):
                    start = time.perf_counter()
                    drawn = renderer.render(hair, view, lights, settings, meshes=self.meshes)
                    best[i][0] = min(best[i][0], (time.perf_counter() - start) * 1e3)
                    best[i][1] = min(best[i][1], float(drawn.report["total_gpu_ms"]))
        finally:
            for renderer in renderers:
                renderer.release()
        return tuple(best[0]), tuple(best[1])

    def once(self, hair, view, lights, settings) -> tuple:
        """(frame, wall ms) of one untimed-warm frame: the references, which are not rows."""
        renderer = Renderer(self.gpu)
        try:
            start = time.perf_counter()
            drawn = renderer.render(hair, view, lights, settings, read=("color",), meshes=self.meshes)
            return drawn, (time.perf_counter() - start) * 1e3
        finally:
            renderer.release()


def machine() -> dict:
    return {"system": platform.system(), "machine": platform.machine(), "python": sys.version.split()[0],
            "processor": platform.processor() or platform.machine()}


def run_report(scene: ReportScene, ctx=None, quick: bool = False, repeat: int = 2,
               progress: Callable[[str], None] = lambda line: None) -> tuple:
    """(report dict, images): the images are the reference frame and each row's frame and FLIP
    map by row id, for page.py."""
    gpu = as_gpu_context(ctx)
    hair = [h if isinstance(h, HairObject) else HairObject(h.name or f"hair {i}", h, version=1)
            for i, h in enumerate(scene.hair)]
    measure = Measurer(gpu, 1 if quick else repeat, scene.meshes)
    factor = QUICK_SUPERSAMPLE if quick else SUPERSAMPLE
    exact = reference_settings(scene.settings, gpu)
    references, images, rows = {}, {}, []

    def reference_for(view, distance):
        key = distance
        if key not in references:
            progress(f"reference {view.width}x{view.height} at {factor}x{factor}"
                     + (f", {distance:g} radii" if distance else ""))
            drawn, wall = measure.once(hair, scaled(view, factor), scene.lights, exact)
            references[key] = (downsample(drawn.color, factor), wall)
        return references[key][0]

    base = reference_for(scene.view, None)
    images["reference"] = base
    convergence = converged(measure, hair, scene, exact, factor, base)
    configs = knob_sweep(scene.settings, quick) + lod_sweep(quick, scene.settings.oit_technique)
    for index, config in enumerate(configs):
        view = at_distance(scene.view, hair, config.distance) if config.distance else scene.view
        reference = reference_for(view, config.distance) if config.distance else base
        drawn, wall, gpu_ms = measure.frame(hair, view, scene.lights, scene.settings.replace(**config.changes))
        crop = hair_crop(reference, drawn.color) if not scene.meshes else hair_rect(view, hair)
        error, errors = image_error(reference[crop], drawn.color[crop])
        row_id = f"r{index:03d}"
        rows.append({"id": row_id, "knob": config.knob, "label": config.label, "config": dict(config.changes),
                     "lod": [o["lod"] for o in drawn.report["objects"]], "distance": config.distance,
                     "tiers": [o["tier"] for o in drawn.report["objects"]],
                     "share": [o["share"] for o in drawn.report["objects"]],
                     "projected_px": max((o["projected_px"] for o in drawn.report["objects"]), default=0.0),
                     "gpu_ms": round(gpu_ms, 3), "wall_ms": round(wall, 3), "flip": round(error.mean_flip, 5),
                     "rmse": round(error.rmse, 6), "psnr": round(error.psnr, 3),
                     "flip_above": round(error.share_above, 5), "mode": drawn.report["mode"],
                     "left_out": [{"pass": p["name"], "reason": p["reason"]} for p in drawn.report["passes"]
                                  if not p["ran"]]})
        images[row_id] = (drawn.color[crop], errors, reference[crop])
        progress(f"[{index + 1}/{len(configs)}] {config.knob} = {config.label}"
                 + (f" at {config.distance:g} radii" if config.distance else "")
                 + f": {wall:.0f} ms, FLIP {error.mean_flip:.4f}")
    report = {"scene": scene.name, "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "machine": machine(), "renderer": gpu.renderer, "size": [scene.view.width, scene.view.height],
              "reference": {"description": describe_reference(exact, factor), "convergence": convergence,
                            "wall_ms": round(references[None][1], 1)},
              "metric": "on the hair's crop (where either frame has hair, 4 px around): mean FLIP (LDR) of the "
                        "sRGB composites over white; RMSE and PSNR of their linear RGB",
              "flip_implementation": flip_implementation(),
              "rows": rows, "calibration": calibrate(rows, technique=scene.settings.oit_technique), "left_out": left_out(rows, measure, scene, hair),
              "meshes": [{"name": m.key, "triangles": m.triangle_count} for m in scene.meshes]}
    return report, images


CROP_MARGIN = 4   # pixels around the hair that the errors count


def hair_crop(reference: np.ndarray, test: np.ndarray, floor: float = 1e-3) -> tuple:
    """The slices of the rectangle where either frame has hair, CROP_MARGIN around it: the
    errors of a small object are not diluted by the empty frame around it (the whole frame
    when neither has any)."""
    hair = (reference[..., 3] > floor) | (test[..., 3] > floor)
    if not hair.any():
        return slice(None), slice(None)
    rows, cols = np.flatnonzero(hair.any(axis=1)), np.flatnonzero(hair.any(axis=0))
    h, w = hair.shape
    return (slice(max(rows[0] - CROP_MARGIN, 0), min(rows[-1] + CROP_MARGIN + 1, h)),
            slice(max(cols[0] - CROP_MARGIN, 0), min(cols[-1] + CROP_MARGIN + 1, w)))


def hair_rect(view: View, hair: list) -> tuple:
    """The slices of the hair's projected bounds, CROP_MARGIN around them: with meshes in the
    frame, alpha no longer says where the hair is (the whole frame when it is off screen)."""
    boxes = [h.strands.bbox() for h in hair if h.strands.strand_count]
    if not boxes:
        return slice(None), slice(None)
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    rect = screen_rect(view.view_matrix, view.projection, lo, hi, view.width, view.height)
    if rect is None or rect[2] <= 0 or rect[3] <= 0:
        return slice(None), slice(None)
    x, y, w, h = rect
    top = view.height - (y + h)
    return (slice(max(top - CROP_MARGIN, 0), min(top + h + CROP_MARGIN, view.height)),
            slice(max(x - CROP_MARGIN, 0), min(x + w + CROP_MARGIN, view.width)))


def describe_reference(exact: Settings, factor: int) -> str:
    ao = f", AO from a {exact.ao_resolution}³ grid" if exact.ambient_occlusion else ", no AO (the scene has none)"
    kernel = (f"PCF radius {exact.pcf_radius} with taps {exact.pcf_stride:g} texels apart (the scene's kernel "
              f"width)" if exact.pcf_radius else "one tap (the scene has no PCF kernel)")
    return (f"{factor}x{factor} supersampled, linked lists sorting {exact.sorted_fragments} (those shaded with the "
            f"PCF kernel, any past them with one shadow tap), none dropped (tiles), the scene's {exact.shadow_map_size}² shadow maps (a deep "
            f"shadow estimate from the first depth per texel: a larger map is another estimate, its spread is "
            f"the convergence's shadow_map_size), {kernel}, strands only{ao}")


def converged(measure: Measurer, hair, scene: ReportScene, exact: Settings, factor: int, base) -> dict:
    """The FLIP from the reference to the frame one step short on each of its knobs, and to
    the frame with the shadow map doubled (both shadow steps keep the kernel's width; a
    reference with no kernel has no PCF step)."""
    doubled = min(exact.shadow_map_size * 2, measure.gpu.max_texture_size, 4096)
    steps = {"supersampling": (max(factor // 2, 1), {}),
             "sorted_fragments": (factor, {"sorted_fragments": exact.sorted_fragments // 2}),
             "shadow_map_size": (factor, same_kernel(exact, doubled, exact.pcf_radius))}
    if exact.pcf_radius:
        steps["pcf_radius"] = (factor, same_kernel(exact, exact.shadow_map_size, exact.pcf_radius - 1))
    out = {}
    for name, (f, changes) in steps.items():
        drawn, _ = measure.once(hair, scaled(scene.view, f), scene.lights, exact.replace(**changes))
        step = downsample(drawn.color, f)
        crop = hair_crop(base, step)
        error, _ = image_error(base[crop], step[crop])
        out[name] = {"step": changes or {"supersample": f}, "flip": round(error.mean_flip, 5)}
    return out


FLIP_MARGIN = 0.02    # a cheaper tier may replace every strand where its FLIP is this close to theirs


def _lod_rows_by_distance(rows: list) -> list:
    """[(projected px, {label: row})] of the distance sweep, smallest first (sizes measured with
    every strand drawn)."""
    by_distance = {}
    for row in rows:
        if row["knob"] == "lod" and row["label"] != "auto":
            by_distance.setdefault(row["distance"], {})[row["label"]] = row
    return sorted(((d["raster"]["projected_px"], d) for d in by_distance.values() if "raster" in d),
                  key=lambda pair: pair[0])


def _serves(row: dict, full: dict, margin: float) -> bool:
    """Within ``margin`` of the full strands' FLIP against the same reference, and cheaper; or
    every strand drawn (a share rule that keeps them all at this size is the full frame)."""
    if row.get("tiers") and all(t == "strands" for t in row["tiers"]):
        return True
    return row["flip"] <= full["flip"] + margin and row["wall_ms"] < full["wall_ms"]


def _share_rule(sizes: list, strand_sizes: list, margin: float) -> tuple:
    """(lod_strands_per_px, the sizes it misses): the smallest rule that serves at every size the
    strands draw; where none does, the one that serves at the most (ties: the larger, which draws
    more strands); 0 (the tier off) when none serves anywhere, None when nothing was swept."""
    steps = sorted({float(r["config"]["lod_strands_per_px"]) for _, d in sizes for r in d.values()
                    if r.get("config", {}).get("lod") == "thinned"})
    if not steps or not strand_sizes:
        return None, []
    misses = {k: [px for px, d in strand_sizes
                  if thinned_label(k) not in d or not _serves(d[thinned_label(k)], d["raster"], margin)]
              for k in steps}
    best = min(steps, key=lambda k: (len(misses[k]), k if not misses[k] else -k))
    if len(misses[best]) == len(strand_sizes):
        return 0.0, []
    return best, misses[best]


def technique_choice(rows: list, technique: str, margin: float = FLIP_MARGIN) -> dict:
    """Which transparency technique the sweep supports for this scene: at each size it swept
    (the scene's view, then each distance) every peer's mean FLIP and wall time beside the
    scene's technique's, and whether it serves (within ``margin`` of that FLIP against the same
    reference, and faster); the choice is the peer that serves at every size (the fastest of
    those), else the scene's own."""
    full = {r["distance"]: r for r in rows if r["knob"] == "lod" and r["label"] == "raster"}
    full.update({None: r for r in rows if r["knob"] == "default"})
    peers = [r for r in rows if r["knob"] in ("oit_technique", "oit_technique_by_size") and r["label"] in OIT_PEERS
             and r["distance"] in full]
    measured = []
    for distance, own in sorted(full.items(), key=lambda pair: -1.0 if pair[0] is None else pair[0]):
        entry = {"distance": distance, "projected_px": own.get("projected_px"),
                 technique: {"flip": own["flip"], "wall_ms": own["wall_ms"]}}
        for r in (r for r in peers if r["distance"] == distance):
            entry[r["label"]] = {"flip": r["flip"], "wall_ms": r["wall_ms"], "time_ratio":
                                 round(r["wall_ms"] / max(own["wall_ms"], 1e-9), 3),
                                 "serves": r["flip"] <= own["flip"] + margin and r["wall_ms"] < own["wall_ms"]}
        measured.append(entry)
    serving = [p for p in OIT_PEERS if p != technique and measured
               and all(p in m and m[p]["serves"] for m in measured)]
    choice = min(serving, key=lambda p: sum(m[p]["wall_ms"] for m in measured)) if serving else technique
    return {"choice": choice, "scene": technique, "measured": measured}


def calibrate(rows: list, margin: float = FLIP_MARGIN, technique: str = "lists") -> dict:
    """The LoD choice the distance sweep supports. At each measured size the cheapest tier whose
    mean FLIP against the converged reference is within ``margin`` of the full strands' own
    (every tier is listed with both numbers). The volume takes over at the largest size at and
    below which (every size measured) it serves so; the strands keep the smallest measured size
    past that (auto blends the two between); the thinned tier's share rule is _share_rule's.
    None where the sweep shows no such size. The transparency technique: technique_choice's."""
    sizes = _lod_rows_by_distance(rows)
    volume_px = None
    for px, d in sizes:
        if "volume" not in d or not _serves(d["volume"], d["raster"], margin):
            break
        volume_px = px
    strand_sizes = [(px, d) for px, d in sizes if volume_px is None or px > volume_px]
    rule, misses = _share_rule(sizes, strand_sizes, margin)
    worse = [px for px, _ in strand_sizes if volume_px is not None]
    measured = []
    for px, d in sizes:
        tiers = {label: {"flip": r["flip"], "wall_ms": r["wall_ms"], "serves": label == "raster" or _serves(r, d["raster"], margin)}
                 for label, r in d.items()}
        cheapest = min((label for label in tiers if tiers[label]["serves"]), key=lambda label: tiers[label]["wall_ms"])
        measured.append({"projected_px": px, "full_flip": d["raster"]["flip"], "tiers": tiers, "cheapest": cheapest})
    return {"flip_margin": margin, "lod_volume_px": volume_px, "lod_raster_px": min(worse) if worse else None,
            "lod_strands_per_px": rule, "share_rule_misses_px": misses, "measured": measured,
            "oit_technique": technique_choice(rows, technique, margin),
            "defaults": {"lod_volume_px": Settings.lod_volume_px, "lod_raster_px": Settings.lod_raster_px,
                         "lod_strands_per_px": Settings.lod_strands_per_px}}


def pareto(rows: list) -> list:
    """The ids of the rows no other row beats on both wall time and FLIP."""
    front, best = [], math.inf
    for row in sorted(rows, key=lambda r: (r["wall_ms"], r["flip"])):
        if row["flip"] < best:
            front.append(row["id"])
            best = row["flip"]
    return front
