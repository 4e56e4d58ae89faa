"""The stability suite (issue 13, item 6): hair, cameras, lights and frames at the edges of
what the renderer takes. Every case renders through the raster path (fragment lists, ShortCut
and forced opaque) and the volume path, and asserts no NaN/Inf in any pixel (colour, depth,
coverage, AOVs), in the report (JSON, as the report file is written) or in the .hair file of
its hair (written and read back equal) -- and one documented behaviour, in its docstring.

Small hair and 64x64 frames unless the case is about size: the whole file runs in well under
a minute on llvmpipe.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hair_preview.addon.jobs import render_job
from hair_preview.addon.render import Light, Settings, View, render_frame
from hair_preview.addon.render.passes.volume_raymarch import camera_inside_box
from hair_preview.addon.render.view import ViewError
from hair_preview.addon.render.volume import voxelize
from hair_preview.addon.render.volume.grid import VolumeError, fit_grid, to_grid
from hair_preview.addon.render.volume.voxelize import largest_resolution
from hair_preview.addon.strands import HairError, StrandSet, concatenate
from hair_preview.addon.formats import hair_format

from test_render_frame import FAST, framed, image_error, sphere_hair, straight_strands, sun

SIZE = 64
BACKGROUND = Settings().background_depth
RASTER = {"lists": Settings(**FAST), "shortcut": Settings(oit_technique="shortcut", **FAST),
          "opaque": Settings(oit_technique="opaque", **FAST)}
VOLUME = Settings(lod="volume", volume_resolution=32, **FAST)
PATHS = {**RASTER, "volume": VOLUME}


# ---- the checks every case makes --------------------------------------------------------------

def all_finite(image: np.ndarray) -> bool:
    """No NaN/Inf in ``image``, without an image-sized mask (8192x8192 frames): the float64 sum
    of float32 values is finite exactly when every value is (2^28 values of at most 3.4e38 cannot
    overflow it)."""
    return bool(np.isfinite(np.sum(image, dtype=np.float64)))


def check_report(report: dict) -> None:
    """The report as the report file is written (``json.dumps(allow_nan=False)``), and every
    number in it a finite Python int or float: no numpy scalar, no NaN, no infinity."""
    json.dumps(report, allow_nan=False)

    def walk(value, where):
        if isinstance(value, dict):
            for key, item in value.items():
                assert isinstance(key, str), f"{where}: key {key!r} is not a string"
                walk(item, f"{where}.{key}")
        elif isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                walk(item, f"{where}[{i}]")
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            assert math.isfinite(value), f"{where} = {value}"
        elif not (value is None or isinstance(value, (str, bool))):
            raise AssertionError(f"{where}: {type(value).__name__} is not a JSON value")

    walk(report, "report")


def check_frame(frame, path: str):
    """No NaN/Inf in any pixel or the report; the images are what Frame says they are."""
    h, w = frame.report["height"], frame.report["width"]
    images = {"color": frame.color, "depth": frame.depth, "coverage": frame.coverage, **frame.aovs}
    assert set(images) >= {"color", "depth", "coverage", "shadow", "fragments"}
    for name, image in images.items():
        assert image.shape[:2] == (h, w), name
        assert all_finite(image), f"{path}: {name} has NaN/Inf"
    assert frame.coverage.min() >= 0.0 and frame.coverage.max() <= 1.0 + 1e-6, path
    assert frame.color[..., :3].min() >= 0.0, path
    assert frame.depth.min() > 0.0, path
    shadow = frame.aovs["shadow"]
    assert shadow.min() >= 0.0 and shadow.max() <= 1.0, path
    scratch = np.empty((min(h, 256), w, 4), np.float32)
    for band in range(0, h, 256):   # bands of rows: no image-sized masks at 8192x8192
        rows = slice(band, band + 256)
        cov = frame.coverage[rows]
        painted = np.multiply(frame.color[rows], (cov == 0.0)[..., None], out=scratch[:len(cov)])
        assert not painted.any(), f"{path}: colour where nothing covers (premultiplied)"
        # where nothing drew, the background depth: a raster pixel without fragments, a volume
        # pixel without alpha
        empty = frame.aovs["fragments"][rows] == 0 if path != "volume" else cov == 0.0
        assert (frame.depth[rows][empty] == BACKGROUND).all(), path
    check_report(frame.report)
    lod = {o["lod"] for o in frame.report["objects"]} if frame.report["strands"] else set()
    assert lod <= {"volume" if path == "volume" else "raster"}, (path, lod)
    return frame


def draw(gpu, hair, view, lights=(), path="lists", settings=None):
    settings = settings if settings is not None else PATHS[path]
    return check_frame(render_frame(hair, view, list(lights), settings, ctx=gpu), path)


def draw_all(gpu, hair, view, lights=(), paths=PATHS) -> dict:
    return {path: draw(gpu, hair, view, lights, path) for path in paths}


def check_hair_file(strands: StrandSet, tmp_path, name: str) -> StrandSet:
    """The .hair of ``strands`` holds only finite floats and reads back equal."""
    path = tmp_path / f"{name}.hair"
    hair_format.write(str(path), strands)
    data = path.read_bytes()
    header = hair_format.HEADER.unpack_from(data)
    assert all(math.isfinite(v) for v in header[5:]), f"{name}: header {header[5:]}"
    got = hair_format.read(str(path))
    assert got.bbox is not None and all(np.isfinite(b).all() for b in got.bbox)
    np.testing.assert_array_equal(got.bbox[0], strands.bbox()[0])
    np.testing.assert_array_equal(got.bbox[1], strands.bbox()[1])
    back = got.strands
    np.testing.assert_array_equal(back.offsets, strands.offsets)
    np.testing.assert_array_equal(back.points, strands.points)
    for key in ("thickness", "transparency", "color"):
        value = getattr(back, key)
        assert np.isfinite(value).all(), f"{name}: {key}"
        if getattr(strands, key) is not None:
            np.testing.assert_array_equal(value, getattr(strands, key), err_msg=f"{name}: {key}")
    return back


def hit(frame, threshold=0.0):
    return frame.coverage > threshold


# ---- strands of 2 and of 64+ points ----------------------------------------------------------

def comb(points: int, thickness=1e-2, length=0.2) -> StrandSet:
    """A 5x3 comb of straight vertical strands across the view, ``points`` points each."""
    xs, ys = np.meshgrid(np.linspace(-0.08, 0.08, 5), np.linspace(-0.02, 0.02, 3))
    starts = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, -length / 2)])
    return straight_strands(starts, (0, 0, 1), length, points=points, thickness=thickness)


def test_strands_of_2_and_96_points(gpu, tmp_path):
    """Strands of 2 points (one segment) and of 96 points draw; a straight strand draws the same
    whatever its point count: the 2-point and the 96-point comb give the same image on every raster
    path (the 95 segment quads tile the one quad), and the volume covers the same pixels (99%: the
    96 points' joints add a voxel sample here and there)."""
    view = View.look_at((0, -0.5, 0), (0, 0, 0), (0, 0, 1), 40.0, SIZE, SIZE, 0.05, 5.0)
    light = [Light.sun((0.5, 1.0, -0.3))]
    two, many = comb(2), comb(96)
    a, b = draw_all(gpu, two, view, light), draw_all(gpu, many, view, light)
    for path in RASTER:
        assert a[path].report["segments"] == 15 and b[path].report["segments"] == 15 * 95
        assert hit(a[path], 0.5).sum() > 100, path
        mae, over = image_error(a[path].color, b[path].color, 0.05)
        assert mae < 1e-5 and over == 0.0, (path, mae, over)
    assert (hit(a["volume"]) == hit(b["volume"])).mean() > 0.99
    # curved strands of 2 and 96 points: finite everywhere, and they draw
    for points in (2, 96):
        hair = sphere_hair(100, points, seed=points)
        for path, frame in draw_all(gpu, hair, framed(hair, SIZE), [sun()]).items():
            assert frame.coverage.max() > 0.0, (points, path)
        check_hair_file(hair, tmp_path, f"sphere_{points}")
    check_hair_file(two, tmp_path, "comb_2")
    check_hair_file(many, tmp_path, "comb_96")


# ---- zero-length and 1e-7 segments -----------------------------------------------------------

def with_repeated_points(hair: StrandSet, offset: float, every: int = 3) -> StrandSet:
    """``hair`` with every ``every``-th point given a twin ``offset`` metres away (across the
    strand): zero-length segments for offset 0, 1e-7 m ones otherwise."""
    counts = hair.points_per_strand
    pick = np.zeros(hair.point_count, bool)
    pick[::every] = True
    repeat = np.where(pick, 2, 1)
    index = np.repeat(np.arange(hair.point_count), repeat)
    twin = np.zeros(len(index), bool)
    twin[np.cumsum(repeat) - 1] = pick           # the second copy of each repeated point
    points = hair.points[index].astype(np.float64)
    points[twin] += np.array([offset, 0.0, 0.0]) if offset else 0.0
    new_counts = np.add.reduceat(repeat, hair.offsets[:-1])
    assert new_counts.sum() == len(index) and (new_counts >= counts).all()
    arrays = {k: getattr(hair, k)[index] for k in ("thickness", "color") if getattr(hair, k) is not None}
    return StrandSet.from_counts(points, new_counts, **arrays)


@pytest.mark.parametrize("offset", [0.0, 1e-7], ids=["zero", "1e-7"])
def test_zero_length_and_tiny_segments(gpu, tmp_path, offset):
    """Zero-length and 1e-7 m segments are legal (validate accepts them; only a strand whose every
    point coincides is refused, by name), draw nothing of their own and do not poison their
    neighbours: on every raster path the image equals the hair without them (mean error < 3e-3), and
    the volume covers the same pixels (99%: a zero-length segment counts its point's voxel once more)."""
    base = sphere_hair(120, 8, seed=3)
    hair = with_repeated_points(base, offset).validate()
    assert hair.segment_count > base.segment_count
    if offset == 0.0:
        d = np.diff(hair.points, axis=0)[hair.segment_indices()[:, 0]]
        assert (np.abs(d).sum(axis=1) == 0).sum() >= hair.point_count // 4
    view = framed(base, SIZE)
    a, b = draw_all(gpu, base, view, [sun()]), draw_all(gpu, hair, view, [sun()])
    for path in RASTER:
        mae, over = image_error(a[path].color, b[path].color, 0.05)
        assert mae < 3e-3 and over < 0.01, (path, mae, over)
    assert (hit(a["volume"]) == hit(b["volume"])).mean() > 0.99
    check_hair_file(hair, tmp_path, "repeated")
    flat = StrandSet.from_counts(np.vstack([base.points[:8], np.zeros((3, 3))]), [8, 3])
    with pytest.raises(HairError, match="strand 1 has zero length"):
        flat.validate()


# ---- coincident strands ----------------------------------------------------------------------

def test_coincident_strands(gpu, tmp_path):
    """Twelve copies of every strand at exactly the same place: the opaque path draws them as one
    (same depth, same colour: the image equals one copy's); the transparent paths composite the
    copies -- coverage 1 - (1 - a)^12 where one copy covers a, never less than one copy -- and
    the volume counts them twelve times (a denser, never emptier, silhouette)."""
    one = sphere_hair(60, 8, seed=5)
    many = concatenate([one] * 12)
    view = framed(one, SIZE)
    a, b = draw_all(gpu, one, view, [sun()]), draw_all(gpu, many, view, [sun()])
    mae, over = image_error(a["opaque"].color, b["opaque"].color, 0.02)
    assert mae < 1e-6 and over == 0.0, (mae, over)
    for path in ("lists", "shortcut"):
        single, stack = a[path].coverage, b[path].coverage
        assert (stack >= single).all(), path
        expect = 1.0 - (1.0 - single) ** 12
        assert np.abs(stack - expect).max() < 1e-3, (path, np.abs(stack - expect).max())
    assert (hit(b["volume"]) | ~hit(a["volume"])).all()
    check_hair_file(many, tmp_path, "coincident")


# ---- centimetre and kilometre scenes, and hair far from the origin ---------------------------

@pytest.mark.parametrize("reach", [1e-4, 1e6], ids=["1e-4 m", "1e6 m"])
def test_scene_scale(gpu, tmp_path, reach):
    """Hair whose coordinates reach 1e-4 m (a 0.2 mm groom) or 1e6 m (a 2000 km one), its camera
    and its Settings' lengths (Settings.in_scene_units) scaled with it, renders the frame of the
    same hair at its natural 0.2 m size: the same image on every path (mean error < 2e-4) and the
    camera depth scaled by the same factor."""
    base = sphere_hair(150, 8, seed=6, thickness=4e-3)
    k = reach / float(np.abs(base.points).max())
    scaled = StrandSet.from_counts(base.points.astype(np.float64) * k, 8,
                                   thickness=base.thickness * k, color=base.color)
    assert np.abs(scaled.points).max() == pytest.approx(reach, rel=1e-5)
    for path, settings in PATHS.items():
        ref = draw(gpu, base, framed(base, SIZE), [sun()], path, settings)
        got = draw(gpu, scaled, framed(scaled, SIZE), [sun()], path, settings.in_scene_units(k))
        mae, over = image_error(ref.color, got.color, 0.05)
        assert mae < 2e-4 and over < 1e-3, (path, mae, over)
        both = hit(ref, 0.2) & hit(got, 0.2)
        assert both.sum() > 50, path
        np.testing.assert_allclose(got.depth[both] / k, ref.depth[both], rtol=2e-3, err_msg=path)
    check_hair_file(scaled, tmp_path, "scaled")


def test_hair_far_from_the_origin(gpu, tmp_path):
    """The 0.2 m hair moved 1e6 m from the origin: float32 positions there are 1/16 m apart, so the
    hair collapses onto a coarse lattice. The renderer still draws what float32 keeps of it --
    finite, no error -- and the render job, which the CLI and Blender go through, refuses it
    beforehand with a HairError that says why and what to do (move it toward the origin)."""
    base = sphere_hair(150, 8, seed=7)
    far = StrandSet.from_counts(base.points.astype(np.float64) + (1e6, 0.0, 0.0), 8,
                                thickness=base.thickness, color=base.color)
    assert len(np.unique(far.points[:, 0])) < 10   # a few lattice planes left of the head
    view = framed(base, SIZE)
    view = View(view.view_matrix @ np.array([[1, 0, 0, -1e6], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
                view.projection, SIZE, SIZE)
    draw_all(gpu, far, view, [sun()])
    with pytest.raises(HairError, match="from the origin.*toward the origin"):
        render_job.check_hair_scale([far], "far.hair")
    check_hair_file(far, tmp_path, "far")


# ---- thickness 1e-6 and larger than the head -------------------------------------------------

def test_thickness_a_micrometre(gpu, tmp_path):
    """1e-6 m strands are drawn at least one pixel wide and faded to their true width, here about 1e-4
    of a pixel: on the coverage-AA paths that is below the 8-bit fragment alpha's half step (1/510),
    so they draw (next to) nothing -- no pixel above 0.01; the opaque path draws them one pixel wide
    at full coverage; the volume turns the tiny cross-section into few strand layers (no more
    pixels than 3e-4 m hair, never a NaN)."""
    base = sphere_hair(300, 8, seed=8)
    thin = StrandSet.from_counts(base.points, 8, thickness=np.full(base.point_count, 1e-6, np.float32),
                                 color=base.color)
    view = framed(base, SIZE)
    frames = draw_all(gpu, thin, view, [sun()])
    for path in ("lists", "shortcut"):
        assert frames[path].coverage.max() < 0.01, path
    assert frames["opaque"].coverage.max() == 1.0 and hit(frames["opaque"]).mean() > 0.05
    normal = draw(gpu, base, view, [sun()], "volume")
    assert hit(frames["volume"]).sum() <= hit(normal).sum()
    check_hair_file(thin, tmp_path, "thin")


def test_thickness_larger_than_the_head(gpu, tmp_path):
    """Strands 0.5 m thick on a 0.2 m head (each wider than the head): the raster paths draw the
    quads as wide as asked and cover most of the frame, opaque; the volume's silhouette is the
    voxels the centre lines pass through -- the same pixels as 3e-4 m hair -- the width adding
    opacity, not area: alpha 1 wherever it covers. Finite everywhere."""
    base = sphere_hair(40, 8, seed=9)
    thick = StrandSet.from_counts(base.points, 8, thickness=np.full(base.point_count, 0.5, np.float32),
                                  color=base.color)
    view = framed(base, SIZE)
    frames = draw_all(gpu, thick, view, [sun()])
    for path in RASTER:
        assert hit(frames[path], 0.99).mean() > 0.5, (path, hit(frames[path], 0.99).mean())
    volume, normal = frames["volume"], draw(gpu, base, view, [sun()], "volume")
    np.testing.assert_array_equal(hit(volume), hit(normal))
    assert hit(volume).any() and (volume.coverage[hit(volume)] > 0.99).all()
    check_hair_file(thick, tmp_path, "thick")


# ---- every strand in one voxel ---------------------------------------------------------------

def pompom(strands=400, points=4, length=0.1, seed=10) -> StrandSet:
    """Strands radiating from one shared root point: every strand passes through its voxel."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(strands, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = np.linspace(0.0, length, points)
    return StrandSet.from_counts((d[:, None] * t[None, :, None]).reshape(-1, 3), points,
                                 thickness=np.full(strands * points, 3e-4, np.float32))


def clump(strands=300, points=8, seed=11) -> StrandSet:
    """One 0.35 m guide strand across the box and ``strands`` tangled strands inside a 1 mm cube
    near its middle, far smaller than a 32^3 voxel of the box (6.5 mm)."""
    rng = np.random.default_rng(seed)
    guide = np.linspace((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1), points)
    tangle = 0.0025 + rng.uniform(0.0, 1e-3, size=(strands * points, 3))   # inside one voxel
    return StrandSet.from_counts(np.vstack([guide, tangle]), points,
                                 thickness=np.full((strands + 1) * points, 3e-4, np.float32))


def test_every_strand_in_one_voxel(gpu, tmp_path):
    """All the strands in one voxel -- a pom-pom whose strands share their root, a tangle inside one
    voxel of its guide strand's box: that voxel counts every strand (the raw count is an int32; the
    density the raymarch samples is a half float, clamped at 65000), every path draws the hair, and
    nothing turns NaN."""
    for name, hair, crowd in (("pompom", pompom(), 400), ("clump", clump(), 300)):
        grid = voxelize(hair, 32, "segment", ctx=gpu)
        try:
            origin, voxel = fit_grid(*hair.bbox(), 32)
            np.testing.assert_array_equal(grid.origin, origin)
            shared = hair.points[8:] if name == "clump" else hair.points[hair.offsets[:-1]]
            cells = np.floor(to_grid(shared, origin, voxel)).astype(int)
            assert (cells == cells[0]).all(), f"{name}: the strands span more than one voxel"
            where = tuple(cells[0])
            assert int(grid.density[where]) >= crowd, (name, int(grid.density[where]))
            assert int(grid.density.max()) == int(grid.density[where])
            assert np.isfinite(grid.filtered).all() and np.isfinite(grid.tangent).all()
        finally:
            grid.release()
        for path, frame in draw_all(gpu, hair, framed(hair, SIZE), [sun()]).items():
            assert frame.coverage.max() > 0.0, (name, path)
        check_hair_file(hair, tmp_path, name)


# ---- the camera inside the hair and on a strand ----------------------------------------------

def test_camera_inside_the_hair(gpu):
    """A camera at the centre of the head, strands all around and behind it: the strands are clipped
    at the near plane (raster), and the volume, whose grid box holds the eye, draws its back faces
    and starts every ray at the near plane too; every path covers part of the frame, nothing nearer
    than the near plane."""
    hair = sphere_hair(400, 8, seed=12, radius=0.1, length=0.12)
    near = 1e-3
    view = View.look_at((0, 0, 0), (0, 1, 0), (0, 0, 1), 90.0, SIZE, SIZE, near, 5.0)
    assert camera_inside_box(view.view_matrix, view.projection, *hair.bbox())
    for path, frame in draw_all(gpu, hair, view, [sun()]).items():
        assert hit(frame).mean() > 0.02, (path, hit(frame).mean())
        assert frame.depth[hit(frame)].min() >= near * (1 - 1e-3), path


def test_camera_on_a_strand(gpu):
    """The eye exactly on a strand point, looking along that strand and across the hair: the segments
    through the eye are clipped at the near plane (their zero eye vector never reaches a normalize)
    and the rest of the hair draws on the raster paths. The volume's eye voxel holds that strand,
    above the isosurface threshold: the whole frame is that voxel's surface at the near plane (the
    rays start there: depth = near, never 0 or behind the eye -- it was -7e-9 before)."""
    hair = sphere_hair(300, 8, seed=13)
    near = 1e-4
    eye, ahead = hair.points[4].astype(np.float64), hair.points[5].astype(np.float64)
    along = View.look_at(eye, ahead, (0, 0, 1), 60.0, SIZE, SIZE, near, 5.0)
    across = View.look_at(eye, (0.0, 0.0, 0.0), (0, 0, 1), 60.0, SIZE, SIZE, near, 5.0)
    for name, view in (("along", along), ("across", across)):
        frames = draw_all(gpu, hair, view, [sun()])
        for path in RASTER:
            assert hit(frames[path]).mean() > 0.005, (name, path)
            assert frames[path].depth[hit(frames[path])].min() >= near, (name, path)
        volume = frames["volume"]
        assert hit(volume).all(), name
        np.testing.assert_allclose(volume.depth, near, rtol=1e-3, err_msg=name)


# ---- a light along the strands, and lights inside the hair -----------------------------------

def test_light_parallel_to_the_strands(gpu):
    """A sun shining straight down vertical strands, seen from the side: Kajiya-Kay's diffuse
    sin(T, L) is 0 and the highlights (T.H near 0) vanish, so the light adds no more than a trace
    (< 1e-3 in any pixel) to the ambient-only image -- no NaN from the parallel vectors -- while the
    same sun across the strands lights them several times brighter."""
    hair = comb(12)
    view = View.look_at((0, -0.5, 0), (0, 0, 0), (0, 0, 1), 40.0, SIZE, SIZE, 0.05, 5.0)
    along, across = Light.sun((0, 0, -1.0), intensity=2.0), Light.sun((1.0, 0.0, 0.0), intensity=2.0)
    for path in PATHS:
        a = draw(gpu, hair, view, [along], path)
        b = draw(gpu, hair, view, [across], path)
        unlit = draw(gpu, hair, view, [], path)
        np.testing.assert_array_equal(a.coverage, unlit.coverage, err_msg=path)
        added = a.color[..., :3] - unlit.color[..., :3]
        assert 0.0 <= added.min() and added.max() < 1e-3, (path, added.min(), added.max())
        covered = hit(a, 0.5)
        assert covered.sum() > 50, path
        lum_a, lum_b = a.color[..., :3].sum(-1)[covered], b.color[..., :3].sum(-1)[covered]
        assert lum_a.min() > 0.0 and lum_b.mean() > 5.0 * lum_a.mean(), (path, lum_a.mean(), lum_b.mean())


def test_lights_inside_the_hair(gpu):
    """A point light at the head's centre and a spot among the strands: the point light's shadow map
    looks from inside (a 120 degree view toward the centre, the rest unshadowed, said in the
    report), both light the hair, every path stays finite."""
    hair = sphere_hair(300, 8, seed=14)
    lights = [Light.point((0.0, 0.0, 0.0), intensity=2.0),
              Light.spot((0.0, -0.12, 0.0), (0.0, 1.0, 0.0), math.radians(60), intensity=2.0)]
    frames = draw_all(gpu, hair, framed(hair, SIZE), lights)
    for path, frame in frames.items():
        assert frame.color[..., :3].max() > 0.0, path
    projections = frames["lists"].report["shadow_map"]["projections"]
    assert "inside" in projections[0], projections


# ---- transparency 0 and 1 --------------------------------------------------------------------

def test_transparency_one_draws_nothing(gpu, tmp_path):
    """Transparency 1 on every point: nothing is drawn on any path (coverage 0 in every pixel, the
    background depth). The frame graph leaves such an object out of every pass, with a note: lists
    and ShortCut would composite nothing of it anyway, but the forced-opaque strands and the volume
    ignore transparency and drew it solid."""
    base = sphere_hair(200, 8, seed=15)
    clear = StrandSet.from_counts(base.points, 8, thickness=base.thickness, color=base.color,
                                  transparency=np.ones(base.point_count, np.float32))
    for path, frame in draw_all(gpu, clear, framed(base, SIZE), [sun()]).items():
        assert frame.coverage.max() == 0.0, (path, frame.coverage.max())
        assert (frame.depth == BACKGROUND).all(), path
        assert any("fully transparent" in n for n in frame.report["notes"]), path
        assert not any(p["ran"] for p in frame.report["passes"]), path
    check_hair_file(clear, tmp_path, "clear")


def test_transparency_zero_picks_the_opaque_path(gpu, tmp_path):
    """Transparency 0 on every point is opaque hair: with coverage AA off the frame graph picks the
    opaque strands pass (no linked lists), and the image equals hair without a transparency array;
    with coverage AA on, the lists still run, for the AA alone."""
    base = sphere_hair(200, 8, seed=16)
    solid = StrandSet.from_counts(base.points, 8, thickness=base.thickness, color=base.color,
                                  transparency=np.zeros(base.point_count, np.float32))
    view = framed(base, SIZE)
    no_aa = Settings(coverage_aa=False, **FAST)
    frame = draw(gpu, solid, view, [sun()], "lists", no_aa)
    ran = {p["name"] for p in frame.report["passes"] if p["ran"]}
    assert frame.report["mode"] == "opaque" and "opaque_strands" in ran and "strand_fragment_lists" not in ran
    ref = draw(gpu, base, view, [sun()], "lists", no_aa)
    np.testing.assert_array_equal(frame.color, ref.color)
    aa = draw(gpu, solid, view, [sun()], "lists")
    assert aa.report["mode"] == "fragment_lists"
    assert any(p["name"] == "strand_fragment_lists" and p["ran"] and "coverage AA" in p["reason"]
               for p in aa.report["passes"])
    draw_all(gpu, solid, view, [sun()])
    check_hair_file(solid, tmp_path, "solid")


# ---- 1x1 and 8192x8192 frames ----------------------------------------------------------------

def test_one_pixel_frame(gpu):
    """A 1x1 frame renders on every path: one finite pixel holding the hair's coverage of it --
    partial on the coverage-AA paths, 1 on the opaque one (its centre hits a strand), what the
    single ray finds in the volume."""
    hair = sphere_hair(200, 8, seed=17, thickness=5e-3)
    frames = draw_all(gpu, hair, framed(hair, 1), [sun()])
    for path, frame in frames.items():
        assert frame.color.shape == (1, 1, 4) and frame.report["width"] == frame.report["height"] == 1
    for path in ("lists", "shortcut"):
        assert 0.0 < frames[path].coverage[0, 0] < 1.0, path
    assert frames["opaque"].coverage[0, 0] == 1.0


def test_8192_frame_and_past_the_gpu_limit(gpu):
    """An 8192x8192 frame renders (forced opaque, a few strands: its images are 1 GiB each) and is
    finite in every pixel; a frame larger than the GPU's largest texture is refused before anything
    is made, with a ViewError naming the size and the limit (not GL's "framebuffer is not
    complete")."""
    hair = sphere_hair(20, 4, seed=18)
    frame = draw(gpu, hair, framed(hair, 8192), [sun()], "opaque")
    assert frame.color.shape == (8192, 8192, 4) and frame.coverage.max() == 1.0
    del frame
    limit = gpu.max_texture_size
    view = framed(hair, 4)
    for size in ((limit + 1, 4), (4, limit + 1)):
        wide = View(view.view_matrix, view.projection, *size)
        with pytest.raises(ViewError, match=f"{size[0]}x{size[1]}.*at most {limit}"):
            render_frame(hair, wide, [sun()], RASTER["opaque"], ctx=gpu)


# ---- 1 and 4 lights --------------------------------------------------------------------------

FOUR_LIGHTS = [Light.sun((0.3, 0.6, -1.0), intensity=1.5),
               Light.spot((0.35, -0.35, 0.35), (-1.0, 1.0, -1.0), math.radians(40), (1.0, 0.8, 0.6), 2.0),
               Light.point((-0.3, -0.3, 0.1), (0.5, 0.6, 1.0), 1.5),
               Light.sun((-0.5, 0.2, -0.4), (0.6, 0.7, 1.0), 1.0)]


def test_one_and_four_lights(gpu):
    """One light and four (the most a frame shades, each with its shadow map) render on every path;
    a fifth is ignored with a note in the report, and the image equals the four lights' image."""
    hair = sphere_hair(200, 8, seed=19)
    view = framed(hair, SIZE)
    for path in PATHS:
        one = draw(gpu, hair, view, FOUR_LIGHTS[:1], path)
        four = draw(gpu, hair, view, FOUR_LIGHTS, path)
        five = draw(gpu, hair, view, FOUR_LIGHTS + [Light.point((0.0, 0.5, 0.0))], path)
        assert one.report["lights"] == 1 and four.report["lights"] == 4 and five.report["lights"] == 4
        if path != "volume":
            assert four.report["shadow_map"]["lights"] == [0, 1, 2, 3]
        assert any("past the first 4 ignored" in n for n in five.report["notes"]), path
        np.testing.assert_array_equal(five.color, four.color)
        assert four.color[..., :3].sum() > one.color[..., :3].sum(), path


# ---- a 32^3 and a 512^3 grid -----------------------------------------------------------------

def test_volume_grids_of_32_and_512(gpu):
    """A 32^3 grid is used as asked. A 512^3 grid's GPU accumulators (count and tangent tensor,
    24 B a voxel: 3 GiB) do not fit one buffer (2 GiB; llvmpipe crashed past it): the frame graph
    draws the finest grid that fits, 447^3, and says so in the report's notes; the voxelizer asked
    for 512^3 directly refuses with a VolumeError naming the sizes instead of crashing."""
    hair = sphere_hair(200, 8, seed=20)
    view = framed(hair, SIZE)
    small = draw(gpu, hair, view, [sun()], "volume")
    assert small.report["objects"][0]["grid"] == 32 and not small.report["notes"]
    big = draw(gpu, hair, view, [sun()], "volume", VOLUME.replace(volume_resolution=512))
    assert largest_resolution(tangents=True) == 447 and largest_resolution(tangents=False) == 512
    assert big.report["objects"][0]["grid"] == 447
    assert any("512\u00b3" in n and "447\u00b3 used" in n for n in big.report["notes"]), big.report["notes"]
    assert hit(big).sum() > 0 and hit(small).sum() > 0
    with pytest.raises(VolumeError, match="512\u00b3 grid with tangents needs 3.0 GiB.*at most 447"):
        voxelize(hair, 512, "segment", ctx=gpu)
