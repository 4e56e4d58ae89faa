"""The overlay in real windows under Xvfb: Debian's Blender 3.4.1 (OpenGL, the add-on loaded the
legacy way) and the chroots' Blender 4.3.2 (Python 3.13) and 5.2.2 (Python 3.14) with the
extension zip installed, each on OpenGL and on Vulkan (Mesa's lavapipe). The OpenGL windows run twice: the attached path, then the offscreen
one (4.3 and 5.2 attach by themselves and go offscreen when HAIR_PREVIEW_OFFSCREEN=1; 3.4 goes
offscreen by itself and attaches when HAIR_PREVIEW_OFFSCREEN=0); Vulkan must take the offscreen path by itself.

tests/window/overlay_shots.py runs the steps inside each window and grabs the X screen; here
the 3D view's pixels are checked: the harness's own quad lands where the view projects it,
the overlay's pixels go when it is off, match the headless render of the same view and
settings within a FLIP threshold, leave the cube in front alone, follow moved points in the
next redraw, draw the curves in the pieces the headless renderer cuts them into, read back only
the hair's rectangle offscreen, and disabling the add-on leaves no handler. Screenshots stay in
out/windows/.
"""
import glob
import json
import os
import subprocess

import numpy as np
import pytest

from helpers import REPO
from window import launch
from window.screen import write_png

ARTIFACTS = os.path.join(REPO, "out", "windows")
STRANDS, POINTS = 1200, 16
# case: (window, HAIR_PREVIEW_OFFSCREEN or None, the path it must take). 3.4 takes the offscreen
# path by itself (its refined frames cannot be built beside its OpenGL draw) and attaches when told.
CASES = {"3.4-attached": ("3.4", "0", "attached"), "3.4-offscreen": ("3.4", None, "offscreen"),
         **{f"{version}-opengl-{path}": (f"{version}-opengl", "1" if path == "offscreen" else None, path)
            for version in ("4.3", "5.2") for path in ("attached", "offscreen")},
         "4.3-vulkan": ("4.3-vulkan", None, "offscreen"), "5.2-vulkan": ("5.2-vulkan", None, "offscreen")}
HAIR_LEVELS = 12       # a pixel differing from the overlay-off shot by more (of 255) shows the overlay
# Mean FLIP error (67 pixels per degree) over the 3D view outside the cube, and over the pixels
# the reference covers (alpha > 0.5). Measured: 0.026 and 0.048 in every OpenGL window, both
# paths; 0.036 and 0.066 on Vulkan, where Blender 4.3 shows the window's upper half one row up
# (its own pixels too: the cube's top edge), so the reference is one row off there.
FLIP_MEAN_MAX, FLIP_HAIR_MAX = 0.05, 0.10


@pytest.fixture(scope="module")
def extension_zip():
    built = subprocess.run(["make", "--no-print-directory", "extension"], cwd=REPO,
                           capture_output=True, text=True, timeout=900)
    assert built.returncode == 0, built.stdout[-2000:] + built.stderr[-2000:]
    zips = glob.glob(os.path.join(REPO, "dist", "hair_preview-*-linux_x64.zip"))
    assert len(zips) == 1, zips
    return zips[0]


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    """One window's run of overlay_shots.py: its result, steps, screenshots and reference inputs."""
    window, forced, path = CASES[request.param]
    why = launch.missing(window)
    if why:
        pytest.skip(f"no {window} window: {why}")
    session = launch.Session(window, os.path.join(ARTIFACTS, request.param))
    try:
        if window != "3.4":
            installed = session.install_zip(request.getfixturevalue("extension_zip"))
            assert installed.returncode == 0, installed.stdout[-2000:] + installed.stderr[-2000:]
        env = {} if forced is None else {"HAIR_PREVIEW_OFFSCREEN": forced}
        output, folder, result = session.run("overlay_shots.py", "run", ["--strands", STRANDS, "--points", POINTS],
                                             env=env)
    finally:
        session.close()
    assert result is not None, f"{request.param}: no result: {output[-3000:]}"
    assert "error" not in result, result["error"]
    shots = dict(np.load(os.path.join(folder, "shots.npz")))
    reference = dict(np.load(os.path.join(folder, "reference.npz")))
    steps = {step["name"]: step for step in result["steps"]}
    return dict(name=request.param, window=window, path=path, result=result, steps=steps,
                shots=shots, reference=reference, folder=folder)


def note(case, **values):
    """Keep a measurement beside the case's screenshots (out/windows/<case>/measured.json)."""
    case.setdefault("measured", {}).update(values)
    with open(os.path.join(case["folder"], "measured.json"), "w") as handle:
        json.dump(case["measured"], handle, indent=1)


def signed(image):
    return image.astype(np.int16)


def overlay_pixels(shot, off):
    """Pixels where ``shot`` differs from the overlay-off ``off`` by more than HAIR_LEVELS."""
    return np.abs(signed(shot) - signed(off)).max(axis=-1) > HAIR_LEVELS


def cube_pixels(off, color):
    """The cube's pixels: Solid shading's flat object colour (within 2 of 255)."""
    want = np.round(np.asarray(color[:3]) * 255).astype(np.int16)
    return np.abs(signed(off) - want).max(axis=-1) <= 2


def project(view, point):
    """A world point to the region's pixel (x right, y down from the top)."""
    clip = np.array(view["projection"]) @ np.array(view["view_matrix"]) @ np.append(point, 1.0)
    ndc = clip[:3] / clip[3]
    return (ndc[0] + 1) / 2 * view["width"], (1 - ndc[1]) / 2 * view["height"]


def srgb_oetf(c):
    c = np.clip(c, 0.0, 1.0)
    return np.where(c < 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)


@pytest.fixture(scope="module")
def reference(case, gpu):
    """The frame the overlay drew, rendered headless from the same strands, look, settings,
    lights, view matrices and region size: (premultiplied linear RGBA, row 0 at the top; what
    it was drawn from)."""
    from hair_preview.addon.render import HairObject, Light, ObjectLook, Renderer, Settings, View
    from hair_preview.addon.strands import StrandSet
    reference = case["reference"]
    meta = json.loads(str(reference["meta"]))
    arrays = {name: reference[name] for name in ("thickness", "color", "transparency", "tangents")
              if name in reference}
    strands = StrandSet(points=reference["points"], offsets=reference["offsets"], **arrays)
    if meta.get("curve"):
        strands.meta["curve"] = meta["curve"]      # drawn as the overlay drew it: Catmull-Rom pieces
    view = meta["view"]
    renderer = Renderer(gpu)
    try:
        frame = renderer.render([HairObject(meta["key"], strands, 1, 0, look=ObjectLook(**meta["look"]))],
                                View(view["view_matrix"], view["projection"], view["width"], view["height"]),
                                [Light(**light) for light in meta["lights"]], Settings(**meta["settings"]),
                                read=("color",))
    finally:
        renderer.release()
    meta["pieces"] = frame.report["objects"][0].get("curve_pieces")
    return frame.color, meta


def displayed(color, display, under):
    """The overlay's encoding (host_over.glsl: exposure, the sRGB OETF, gamma, on straight
    colour, then "over" with premultiplied alpha) composited over the 8-bit pixels ``under``."""
    alpha = color[..., 3:4]
    straight = np.where(alpha > 0, color[..., :3] / np.maximum(alpha, 1e-12), 0.0) * 2.0 ** display["exposure"]
    shown = srgb_oetf(straight) if display["display"] == "srgb" else np.clip(straight, 0, 1)
    shown = shown ** (1.0 / display["gamma"])
    return shown * alpha + under / 255.0 * (1.0 - alpha)


def test_the_harness_quad_lands_where_the_view_projects_it(case):
    """The screenshot and its crop are the 3D view's pixels: a POST_VIEW quad of a known colour
    covers the rectangle its corners project to, behind the cube."""
    shot, view = case["shots"]["quad"], case["result"]["view"]
    magenta = (shot[..., 0] > 200) & (shot[..., 1] < 60) & (shot[..., 2] > 200)
    corners = np.array([project(view, c) for c in case["steps"]["quad"]["corners"]])
    rows, cols = np.nonzero(magenta)
    assert len(rows) > 1000, "the quad is not on screen"
    found = np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1])
    expected = np.array([*corners.min(axis=0), *corners.max(axis=0)])
    np.testing.assert_allclose(found, expected, atol=3, err_msg="the quad is off where the view puts it")
    cube = cube_pixels(case["shots"]["off"], case["result"]["cube_color"])
    assert cube.sum() > 1000 and not (magenta & cube).any(), "the cube must hide the quad behind it"


def test_overlay_off_leaves_no_hair_pixels(case):
    """Turned on, the overlay changes a good part of the view; turned off again, the view is
    pixel for pixel what it was before."""
    shots = case["shots"]
    drawn = overlay_pixels(shots["on"], shots["off"])
    note(case, overlay_pixels=int(drawn.sum()), view_pixels=int(drawn.size))
    assert drawn.sum() > 0.2 * drawn.size, "the overlay drew too little hair"
    assert np.array_equal(shots["off_after"], shots["off"]), "turning the overlay off left pixels behind"
    assert case["steps"]["off_after"]["status"].startswith("off:")


def test_overlay_matches_the_headless_render(case, reference):
    """The view with the overlay on against the headless frame encoded as the overlay encodes it
    and composited over the overlay-off shot of the same view (background and cube), by FLIP;
    the cube's pixels are left out (the next test has them)."""
    import flip_evaluator as flip
    color, meta = reference
    shots = case["shots"]
    expected = displayed(color, meta["display"], shots["off"].astype(np.float64))
    got = shots["on"] / 255.0
    error, _mean, _params = flip.evaluate(expected.astype(np.float32), got.astype(np.float32), "LDR",
                                          applyMagma=False)
    error = error.reshape(error.shape[:2])
    outside = ~cube_pixels(shots["off"], case["result"]["cube_color"])
    hair = outside & (color[..., 3] > 0.5)
    mean, hair_mean = float(error[outside].mean()), float(error[hair].mean())
    write_png(os.path.join(case["folder"], "reference.png"), np.round(expected * 255).astype(np.uint8))
    grey = np.round(np.clip(error, 0, 1) * 255).astype(np.uint8)
    write_png(os.path.join(case["folder"], "flip.png"), np.repeat(grey[..., None], 3, axis=-1))
    note(case, flip_mean_outside_cube=mean, flip_mean_hair=hair_mean, hair_pixels=int(hair.sum()))
    assert mean <= FLIP_MEAN_MAX and hair_mean <= FLIP_HAIR_MAX, (mean, hair_mean)


def test_the_cube_hides_the_hair_behind_it(case, reference):
    """Where the cube is in front of hair (the reference covers the pixel), the view shows the
    cube as it was with the overlay off."""
    color, _meta = reference
    shots = case["shots"]
    behind = cube_pixels(shots["off"], case["result"]["cube_color"]) & (color[..., 3] > 0.5)
    assert behind.sum() > 1000, "the reference has too little hair behind the cube"
    change = np.abs(signed(shots["on"]) - signed(shots["off"]))[behind].max(axis=-1)
    note(case, cube_pixels_with_hair_behind=int(behind.sum()), cube_pixels_changed=int((change > 0).sum()),
         cube_largest_change=int(change.max()))
    assert change.max() <= 2, "hair drawn over the cube"


def test_moving_points_moves_the_hair_in_the_next_redraw(case):
    """The first redraw after the points moved along x (the event loop's own, after the area is
    tagged as an operator tags it): the hair's pixels per column, before and after, line up best
    at a shift the view projects the move to (between its near and far points' shifts)."""
    shots, view = case["shots"], case["result"]["view"]
    assert case["steps"]["moved"]["redraws"] == 1
    before = overlay_pixels(shots["on"], shots["off"]).sum(axis=0).astype(np.float64)
    after = overlay_pixels(shots["moved"], shots["moved_off"]).sum(axis=0).astype(np.float64)
    points = case["reference"]["points"][::97]
    moves = [project(view, p + case["result"]["move"])[0] - project(view, p)[0] for p in points]
    low, high = np.percentile(moves, [2, 98])
    shifts = np.arange(-150, 151)
    found = int(shifts[int(np.argmax([np.dot(np.roll(before, k), after) for k in shifts]))])
    note(case, moved_px=found, projected_move_px=[float(low), float(high)])
    assert low > 20 and low - 2 <= found <= high + 2


def test_disabling_the_addon_leaves_no_handler(case):
    """Disabled with the overlay on, the add-on leaves nothing in Blender's handler lists or
    timers, and the next redraw is the overlay-off view."""
    step = case["steps"]["disabled"]
    assert step["leftovers"] == []
    assert step["status"] == "off: the overlay is not registered"
    assert np.array_equal(case["shots"]["disabled"], case["shots"]["moved_off"]), "something still draws"


def test_the_window_takes_the_expected_path(case):
    """Attached on OpenGL from 4.2, offscreen in 3.4; either when told; offscreen by itself on Vulkan."""
    report = case["steps"]["on"]["report"]
    vulkan = case["window"].endswith("-vulkan")
    assert report["path"] == case["path"], case["steps"]["on"]["status"]
    assert case["result"]["backend"] == ("VULKAN" if vulkan else "OPENGL")


def test_the_overlay_cuts_the_curves_as_its_headless_twin(case, reference):
    """Blender's hair curves are Catmull-Rom unless made otherwise (the harness's are poly on
    3.4): the overlay reads the curve form in the window's Blender and cuts their segments into the pieces the headless renderer cuts them
    into at this view (tests/test_curve_pieces.py: within half a pixel of Blender's evaluated
    points up close). At the harness's distance a segment is under 4 pixels: one piece, the
    control polygon, at no extra cost."""
    drawn = case["steps"]["on"]["report"]["objects"][0]
    curve = reference[1]["curve"]
    note(case, curve_pieces=drawn["curve_pieces"], curve=curve)
    assert curve["type"] in ("catmull_rom", "poly") and curve["resolution"] >= 1   # the harness's own curves
    assert drawn["curve_pieces"] == reference[1]["pieces"] == 1


def test_the_offscreen_hand_over_reads_back_only_the_hair(case):
    """Offscreen, a frame sends back the hair's rectangle only: half-float colour and depth, 12
    bytes a pixel of it, where a whole RGBA32F + R32F frame was 20 a pixel."""
    report = case["steps"]["on"]["report"]
    if report["path"] != "offscreen":
        pytest.skip("the attached path reads nothing back")
    x, top, w, h = report["hand_over_rect"]
    whole = 20 * report["width"] * report["height"]
    note(case, read_back_bytes=report["read_back_bytes"], whole_frame_bytes=whole, hand_over_rect=[x, top, w, h])
    assert report["read_back_bytes"] == 12 * w * h <= 0.6 * whole
