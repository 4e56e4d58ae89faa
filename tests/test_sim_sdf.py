"""Mesh collisions (addon/sim/sdf.py, mesh_distance.py, capsules.py and gpu_shaders/sim/sdf.glsl):
signed distance fields of triangle meshes against analytic and brute-force distances, the push
out of them with friction, two-radius capsules against the union of their balls, and the GLSL
against the numpy reference.

The meshes: tests/collider_meshes.py."""
import math
import time

import numpy as np
import pytest

from collider_meshes import box_mesh, head_mesh, radial_mesh
from hair_preview.addon.gpu import shader_source
from hair_preview.addon.sim import capsules, mesh_distance, sdf
from hair_preview.addon.sim.frames import safe_normalize
from hair_preview.addon.sim.gpu import sim_defines
from hair_preview.addon.sim.params import SimError

pytestmark = pytest.mark.blender_free

GRAVITY = np.array([0.0, 0.0, -9.81])

def node_points(field):
    nz, ny, nx = field.distances.shape
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return field.origin.astype(np.float64) + field.voxel * np.stack([i, j, k], -1)


# ---- independent references -----------------------------------------------------------------------

def brute_distance(p, v, t):
    """Unsigned distance from one point to a mesh: every triangle, barycentric projection or edges."""
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    best = np.full(len(t), np.inf)
    for x, y in ((a, b), (b, c), (c, a)):
        e = y - x
        s = np.clip(np.einsum("ij,ij->i", p - x, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0, 1)
        best = np.minimum(best, np.linalg.norm(p - x - s[:, None] * e, axis=1))
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    ok = den > 1e-300
    bv = np.where(ok, (d11 * d20 - d01 * d21) / np.where(ok, den, 1), -1)
    bw = np.where(ok, (d00 * d21 - d01 * d20) / np.where(ok, den, 1), -1)
    n = np.cross(v0, v1)
    plane = np.abs(np.einsum("ij,ij->i", v2, n)) / np.maximum(np.linalg.norm(n, axis=1), 1e-300)
    inside = ok & (bv >= 0) & (bw >= 0) & (bv + bw <= 1)
    return float(np.min(np.where(inside, np.minimum(plane, best), best)))


def winding_number(p, v, t):
    """The generalized winding number of a closed mesh about p (van Oosterom-Strackee solid angles)."""
    a, b, c = v[t[:, 0]] - p, v[t[:, 1]] - p, v[t[:, 2]] - p
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb \
        + np.einsum("ij,ij->i", b, c) * la
    return float(np.sum(2 * np.arctan2(det, den)) / (4 * math.pi))


def box_distance(p, half):
    return np.linalg.norm(np.maximum(np.abs(p) - half, 0), axis=-1) + np.minimum((np.abs(p) - half).max(axis=-1), 0)


def balls_distance(p, a, b, r0, r1, steps=20001):
    """Signed distance to the cone-sphere and its outward normal, as the hull of the two balls is
    the union of the balls between them (centre a + t (b - a), radius r0 + t (r1 - r0)): d(p) =
    min over t of |p - c(t)| - r(t), inside too (the deepest ball tangent at the nearest boundary
    point), a convex function of t minimised by dense sampling."""
    t = np.linspace(0.0, 1.0, steps)
    best = np.empty(len(p))
    normal = np.empty((len(p), 3))
    for i, q in enumerate(p):
        offset = q - (a + t[:, None] * (b - a))
        values = np.linalg.norm(offset, axis=1) - (r0 + t * (r1 - r0))
        k = int(values.argmin())
        best[i], normal[i] = values[k], offset[k] / max(np.linalg.norm(offset[k]), 1e-300)
    return best, normal


# ---- fields of meshes ---------------------------------------------------------------------------

def test_a_cube_field_is_the_box_distance():
    v, t = box_mesh()
    field = sdf.sdf_from_triangles(v, t, resolution=33, padding=0.25)
    assert field.resolution == (33, 33, 33) and field.distances.dtype == np.float32
    exact = box_distance(node_points(field), 0.5)
    assert np.abs(field.distances - exact).max() < 1e-5          # exact at the nodes, inside and out
    clear = np.abs(exact) > 1e-6
    assert np.array_equal(field.distances[clear] < 0, exact[clear] < 0)


def test_a_sphere_field_is_within_its_tessellation_of_the_sphere():
    v, t = radial_mesh(lambda d: np.full(len(d), 0.1), 40, 80)
    field = sdf.sdf_from_triangles(v, t, resolution=40, padding=0.03)
    exact = np.linalg.norm(node_points(field), axis=-1) - 0.1
    sag = 0.1 * (1 - math.cos(math.pi / 40))                       # the facets' depth under the sphere
    assert np.abs(field.distances - exact).max() < max(sag, 1e-6) + 1e-6 < field.voxel
    clear = np.abs(exact) > sag
    assert np.array_equal(field.distances[clear] < 0, exact[clear] < 0)


def test_a_head_field_matches_brute_force_distance_and_winding_sign():
    v, t = head_mesh(24, 48)
    field = sdf.sdf_from_triangles(v, t, resolution=32, padding=0.02)
    p = node_points(field).reshape(-1, 3)
    d = field.distances.reshape(-1)
    rng = np.random.default_rng(4)
    near = np.flatnonzero(np.abs(d) < 2 * field.voxel)
    picked = np.concatenate([rng.choice(len(d), 150, replace=False), rng.choice(near, 150, replace=False)])
    for k in picked:
        assert abs(abs(d[k]) - brute_distance(p[k], v, t)) < 1e-6
        if abs(d[k]) > 1e-4:
            assert (winding_number(p[k], v, t) > 0.5) == (d[k] < 0), (k, d[k])


def test_a_64_cubed_head_of_10k_triangles_builds_quickly():
    """The brief's budget: a 64^3 field of a 10k-triangle head well under 2 s on 2 cores. Asserted
    loosely (shared test machines); the measured times are printed (pytest -s)."""
    v, t = head_mesh()
    assert 9000 < len(t) < 11000
    start, cpu = time.perf_counter(), time.process_time()
    field = sdf.sdf_from_triangles(v, t, resolution=64, padding=0.02)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    print(f"64^3 head field, {len(t)} triangles, {mesh_distance.WORKERS} workers: {wall:.2f} s wall, {cpu:.2f} s cpu")
    assert field.resolution[0] == 64 or field.resolution[2] == 64
    assert wall < 10.0


def test_an_open_mesh_is_signed_by_the_side_of_its_nearest_face():
    v, t = box_mesh()
    top_open = t[[i for i in range(len(t)) if not (v[t[i]][:, 2] > 0.4).all()]]
    field = sdf.sdf_from_triangles(v, top_open, resolution=24, padding=0.2)
    d, _ = sdf.sample(field, [[0.0, 0.0, -0.3], [0.0, 0.0, -0.8], [0.0, 0.8, 0.0]])
    assert d[0] < 0 and d[1] > 0 and d[2] > 0
    assert np.isfinite(field.distances).all()


@pytest.mark.parametrize("bad, words", [
    (dict(vertices=np.zeros((0, 3)), triangles=np.zeros((0, 3), int)), "at least one triangle"),
    (dict(resolution=4), "8..256"), (dict(resolution=300), "8..256"), (dict(resolution=32.0), "8..256"),
    (dict(padding=-1.0), "padding"), (dict(padding=float("nan")), "padding"),
    (dict(triangles=np.array([[0, 1, 9]])), "index"),
    (dict(vertices=np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]])), "finite"),
    (dict(vertices=np.zeros((3, 3)), padding=0.0), "spans"),
])
def test_bad_meshes_and_sizes_are_refused_before_any_work(bad, words):
    args = dict(vertices=np.eye(3), triangles=np.array([[0, 1, 2]]), resolution=16, padding=0.1)
    args.update(bad)
    with pytest.raises(SimError, match=words):
        sdf.sdf_from_triangles(args["vertices"], args["triangles"], args["resolution"], args["padding"])


def test_degenerate_triangles_leave_no_nan():
    v, t = box_mesh()
    v = np.concatenate([v, [[0.2, 0.2, 0.2], [0.2, 0.2, 0.2], [0.9, 0.0, 0.0]]])
    t = np.concatenate([t, [[8, 9, 10], [8, 8, 8], [8, 10, 10]]])          # zero area, a point, a sliver
    field = sdf.sdf_from_triangles(v, t, resolution=16, padding=0.1)
    assert np.isfinite(field.distances).all()


# ---- sampling ------------------------------------------------------------------------------------

def test_sampling_is_trilinear_inside_and_grows_outside():
    v, t = box_mesh()
    field = sdf.sdf_from_triangles(v, t, resolution=17, padding=0.25)
    d, g = sdf.sample(field, [[0.0, 0.0, 0.7], [0.7, 0.0, 0.0]])
    assert np.allclose(d, 0.2, atol=1e-5) and np.allclose(g, [[0, 0, 1], [1, 0, 0]], atol=1e-5)
    far = np.array([[0.0, 0.0, 5.0], [4.0, -4.0, 0.0], [1e5, 0.0, 0.0]])
    d, g = sdf.sample(field, far)
    assert np.allclose(d, box_distance(far, 0.5), rtol=0.05) and (d > 3).all()
    assert np.allclose(safe_normalize(g, sdf.UP)[0], [0, 0, 1], atol=1e-5)
    d, g = sdf.sample(field, [[np.nan, 0, 0], [np.inf, 0, 0]])
    assert np.isinf(d).all() and (g == 0).all()
    x = np.array([[np.nan, 0, 0], [0, 0, 0]], np.float32)             # a lost point stays lost; the centre
    out = sdf.collide_sdf(x, x, field, 0.01, 0.4)[0]                  # (a corner of the medial axis) goes
    assert np.isnan(out[0, 0]) and sdf.sample(field, out[1])[0] > -0.1  # most of the way out in two pushes
    assert np.isnan(capsules.collide_capsules(x, x, [[0, 0, 0, 1, 0, 0, 0, 1]], 0.4)[0][0, 0])
    shaped, _ = sdf.sample(field, np.zeros((2, 5, 3)))
    assert shaped.shape == (2, 5) and np.allclose(shaped, -0.5, atol=1e-5)


def transform(angle=0.7, scale=(1.3, 1.3, 1.3), shift=(0.3, -0.2, 1.0)):
    """(local_to_world, world_to_local) of a turn about (1, 1, 0), a scale and a shift."""
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    m = np.eye(4)
    m[:3, :3] = (np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k) @ np.diag(scale)
    m[:3, 3] = shift
    return m, np.linalg.inv(m)


def test_a_transformed_field_reads_like_the_field_of_the_moved_mesh():
    v, t = head_mesh(24, 48)
    local_field = sdf.sdf_from_triangles(v, t, resolution=32, padding=0.03)
    rng = np.random.default_rng(1)
    local = rng.uniform(-0.12, 0.12, (400, 3))
    for scale, tolerance in (((1.0, 1.0, 1.0), 1e-5), ((1.3, 1.3, 1.3), 1e-5)):
        to_world, to_local = transform(scale=scale)
        world = local @ to_world[:3, :3].T + to_world[:3, 3]
        d, g = sdf.sample_transformed(local_field, to_local, world)
        d0, g0 = sdf.sample(local_field, local)
        assert np.allclose(d, d0 * scale[0], atol=tolerance)
        assert np.allclose(g, g0 @ to_world[:3, :3].T / scale[0], atol=1e-4)
    to_world, to_local = transform(scale=(1.0, 1.6, 0.8))          # non-uniform: near a flat face
    bv, bt = box_mesh((0.5, 0.5, 0.5))
    box_field = sdf.sdf_from_triangles(bv, bt, resolution=32, padding=0.3)
    near_face = np.stack([rng.uniform(-0.3, 0.3, 100), rng.uniform(-0.3, 0.3, 100), rng.uniform(0.45, 0.6, 100)], 1)
    world = near_face @ to_world[:3, :3].T + to_world[:3, 3]
    d, _ = sdf.sample_transformed(box_field, to_local, world)
    assert np.allclose(d, (near_face[:, 2] - 0.5) * 0.8, atol=1e-5)


def test_points_carried_with_a_collider():
    _, before = transform(angle=0.2)
    _, after = transform(angle=0.9, shift=(1.0, 0.0, 0.0))
    p = np.random.default_rng(2).normal(size=(10, 3))
    carried = sdf.moved_with(p, before, after)
    assert np.allclose(carried @ after[:3, :3].T + after[:3, 3], p @ before[:3, :3].T + before[:3, 3], atol=1e-5)


# ---- collisions and friction ------------------------------------------------------------------------

def test_points_inside_the_head_end_up_outside():
    v, t = head_mesh(24, 48)
    field = sdf.sdf_from_triangles(v, t, resolution=48, padding=0.03)
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.13, 0.13, (4000, 3)) + [0.0, 0.0, -0.05]
    d, _ = sdf.sample(field, points)
    inside = points[d < 0]
    assert len(inside) > 300
    radius = 0.002
    out, prev = sdf.collide_sdf(inside, inside, field, radius, 0.4)
    assert prev is not None and np.array_equal(prev, inside.astype(np.float32))
    for k in range(len(out)):                                   # outside the mesh itself
        assert winding_number(out[k].astype(np.float64), v, t) < 0.5, inside[k]
    d_out, _ = sdf.sample(field, out)                          # and as the field reads it, but for
    assert np.median(d_out) > 0.9 * radius and d_out.min() > -0.5 * field.voxel     # rims finer than a voxel
    far = points[d > 0.05]
    assert np.array_equal(sdf.collide_sdf(far, far, field, radius, 0.4)[0], far.astype(np.float32))


def incline(angle_deg=20.0):
    """A 2 x 2 x 0.5 m slab turned ``angle_deg`` about y, its field, and its top face's normal."""
    a = math.radians(angle_deg)
    turn = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    v, t = box_mesh((1.0, 1.0, 0.25), turn)
    return sdf.sdf_from_triangles(v, t, resolution=64, padding=0.1), turn @ [0, 0, 1.0]


def slide(field, normal, friction, seconds=1.0, fps=120, radius=0.01):
    """A point set on the slab's top face under gravity (Verlet, collisions every step): how far
    it moves in ``seconds``."""
    h = 1.0 / fps
    x = x_prev = (normal * (0.25 + radius)).astype(np.float32)[None]
    start = x.copy()
    for _ in range(int(seconds * fps)):
        moved = (x + (x - x_prev) + GRAVITY * h * h).astype(np.float32)
        x_prev, x = x, sdf.collide_sdf(moved, x, field, radius, friction)[0]
    return float(np.linalg.norm(x - start))


def test_friction_holds_a_point_on_a_20_degree_slope_that_slides_without_it():
    """tan 20 deg = 0.36: Coulomb friction 0.4 holds a resting point, 0 lets it slide at g sin 20."""
    field, normal = incline(20.0)
    assert slide(field, normal, 0.4) < 1e-3
    travel = slide(field, normal, 0.0)
    assert travel > 0.1 and travel == pytest.approx(0.5 * 9.81 * math.sin(math.radians(20)), rel=0.05)
    assert slide(field, normal, 0.3) > 0.1                        # 0.3 < tan 20 deg: kinetic, it slides


def test_contact_pushes_out_along_the_normal_and_friction_only_across_it():
    x = np.array([[0.0, 0.0, -0.1], [0.0, 0.0, -0.1], [0.0, 0.0, 0.5]], np.float32)
    prev = np.array([[-0.03, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.4]], np.float32)
    gradient = np.array([[0, 0, 2.0], [0, 0, 2.0], [0, 0, 1.0]], np.float32)
    out = sdf.contact(x, prev, np.array([-0.1, -0.1, 0.5], np.float32), gradient, 0.0, 0.4)
    assert np.allclose(out[0], [-0.03, 0.0, 0.0])                 # |tangential| 0.03 < 0.4 * 0.1: static
    assert np.allclose(out[1], [-0.04, 0.0, 0.0])                 # kinetic: the step of 1.0 shortened by 0.04
    assert np.array_equal(out[2], x[2])                           # not touching
    assert np.allclose(sdf.contact(x[:1], prev[:1], np.float32([-0.1]), gradient[:1], 0.0, 0.0), [[0, 0, 0]])
    assert np.isfinite(sdf.contact(x[:1], prev[:1], np.float32([-0.1]), np.zeros((1, 3), np.float32), 0.0, 0.4)).all()
    field = sdf.sdf_from_triangles(*box_mesh(), resolution=8, padding=0.1)
    with pytest.raises(SimError, match="friction"):
        sdf.collide_sdf(x, prev, field, 0.01, -1.0)
    with pytest.raises(SimError, match="radius"):
        sdf.collide_sdf(x, prev, field, float("inf"), 0.4)


# ---- capsules --------------------------------------------------------------------------------------

CAPSULES = [((0, 0, 0), (1.0, 0.2, 0.0), 0.3, 0.1), ((0, 0, 0), (0.0, 0.0, 0.8), 0.1, 0.35),
            ((0, 0, 0), (0.5, 0.5, 0.5), 0.2, 0.2), ((0.1, 0, 0), (0.1, 0, 0), 0.25, 0.25),
            ((0, 0, 0), (0.2, 0.0, 0.0), 0.5, 0.1), ((0, 0, 0), (1.0, 0.0, 0.0), 0.0, 0.2)]


@pytest.mark.parametrize("a, b, r0, r1", CAPSULES)
def test_capsule_distance_is_the_cone_spheres_inside_and_out(a, b, r0, r1):
    rng = np.random.default_rng(5)
    p = rng.uniform(-0.7, 1.3, (300, 3))
    d, n = capsules.capsule_distance(p, a, b, r0, r1)
    ref_d, ref_n = balls_distance(p, np.array(a, float), np.array(b, float), r0, r1)
    assert (d < 0).any() and (d > 0).any()
    assert np.abs(d - ref_d).max() < 2e-6
    assert np.einsum("ij,ij->i", n, ref_n).min() > 0.9999 and np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5)


def test_capsule_degenerate_inputs_give_no_nan():
    on_axis = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0, 0], [2, 0, 0], [-1, 0, 0]], np.float32)
    for a, b, r0, r1 in [((0, 0, 0), (1, 0, 0), 0.0, 0.0), ((0, 0, 0), (1, 0, 0), 0.3, 0.1),
                         ((0, 0, 0), (0, 0, 0), 0.0, 0.0), ((0, 0, 0), (0, 0, 0), 0.2, 0.4),
                         ((0, 0, 0), (1, 0, 0), 2.0, 0.1)]:
        d, n = capsules.capsule_distance(on_axis, a, b, r0, r1)
        assert np.isfinite(d).all() and np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5), (a, b, r0, r1)
        x, _ = capsules.collide_capsules(on_axis, on_axis, [[*a, r0, *b, r1]], 0.4)
        assert np.isfinite(x).all()
    d, _ = capsules.capsule_distance(on_axis, (0, 0, 0), (1, 0, 0), 0.0, 0.0)
    assert np.allclose(d, [0, 0, 0, 1, 1])                                # a segment


def test_collide_capsules_pushes_out_with_friction_and_refuses_bad_rows():
    rows = np.array([[0, 0, 0, 0.3, 1, 0, 0, 0.1], [3, 0, 0, 0.5, 3, 0, 0, 0.5]], np.float32)   # a cone, a sphere
    rng = np.random.default_rng(6)
    x = rng.uniform(-0.5, 3.5, (2000, 3)).astype(np.float32)
    out, prev = capsules.collide_capsules(x, x, rows, 0.4, margin=0.01)
    assert np.array_equal(prev, x)
    for row in rows:
        d, _ = capsules.capsule_distance(out, row[:3], row[4:7], row[3], row[7])
        assert d.min() > 0.01 - 1e-5
    outside = np.ones(len(x), bool)
    for row in rows:
        outside &= capsules.capsule_distance(x, row[:3], row[4:7], row[3], row[7])[0] > 0.01
    assert np.array_equal(out[outside], x[outside]) and (~outside).sum() > 20
    for bad in ([[0, 0, 0, -0.1, 1, 0, 0, 0.1]], [[0, 0, 0, 0.1, np.nan, 0, 0, 0.1]], np.zeros((2, 7))):
        with pytest.raises(SimError):
            capsules.collide_capsules(x, x, bad, 0.4)


def test_fit_capsule_encloses_the_points_and_follows_their_taper():
    rng = np.random.default_rng(7)
    a, b, r0, r1 = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.6, 0.2]), 0.15, 0.05
    p = rng.uniform(-0.3, 0.9, (20000, 3))
    p = p[capsules.capsule_distance(p, a, b, r0, r1)[0] < 0]                # a cloud filling a cone-sphere
    fa, fr0, fb, fr1 = capsules.fit_capsule(p)
    assert capsules.round_cone(p, fa, fb, fr0, fr1, np.float64)[0].max() <= 1e-9
    if np.linalg.norm(fa - a) > np.linalg.norm(fa - b):
        fa, fr0, fb, fr1 = fb, fr1, fa, fr0
    assert np.linalg.norm(fa - a) < 0.05 and np.linalg.norm(fb - b) < 0.05
    assert fr0 == pytest.approx(r0, abs=0.03) and fr1 == pytest.approx(r1, abs=0.03) and fr0 > 2 * fr1
    ball = capsules.fit_capsule(np.array([[1.0, 2.0, 3.0]] * 4))
    assert np.allclose(ball[0], [1, 2, 3]) and np.array_equal(ball[0], ball[2]) and ball[1] == ball[3] == 0
    with pytest.raises(SimError):
        capsules.fit_capsule(np.zeros((0, 3)))


# ---- the GLSL against the numpy ----------------------------------------------------------------------

KERNEL = """
#include "sim/sdf.glsl"
layout(local_size_x = 64) in;
layout(std430, binding = 15) readonly buffer TestPoints { vec4 test_points[]; };    // x, x_prev per point
layout(std430, binding = 16) writeonly buffer TestResults { vec4 test_results[]; };
uniform uint test_count;
uniform uint test_second;          // where the second field's record starts
uniform float test_radius;
uniform float test_friction;
uniform float test_margin;
uniform vec4 test_a;
uniform vec4 test_b;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= test_count) return;
    vec3 x = test_points[2u * i].xyz;
    vec3 x_prev = test_points[2u * i + 1u].xyz;
    vec3 g;
    float d = sim_sdf_sample_local(0u, x, g);
    test_results[6u * i] = vec4(d, g);
    d = sim_sdf_sample(test_second, x, g);
    test_results[6u * i + 1u] = vec4(d, g);
    test_results[6u * i + 2u] = vec4(sim_sdf_collide(test_second, x, x_prev, test_radius, test_friction),
                                     float(sim_sdf_next(test_second)));
    vec3 n;
    d = sim_capsule_distance(x, test_a, test_b, n);
    test_results[6u * i + 3u] = vec4(d, n);
    test_results[6u * i + 4u] = vec4(sim_capsule_collide(x, x_prev, test_a, test_b, test_margin, test_friction), 0.0);
    d = sim_capsule_distance(x, vec4(test_a.xyz, 0.5), vec4(test_a.xyz, 0.2), n);     // a lone sphere
    test_results[6u * i + 5u] = vec4(d, n);
}
"""


def test_the_glsl_matches_the_numpy(gpu, tmp_path):
    """sdf.glsl built through shader_source (its includes and its define check) into a kernel
    that runs every function on the same points as the numpy; agreement within 1e-5 of each
    value's scale (the fields' extent, unit gradients and normals)."""
    if not gpu.tier.compute:
        pytest.skip("GL 4.3 compute not available")
    (tmp_path / "sim").mkdir()
    for name in ("sim_common.glsl", "sdf.glsl"):
        (tmp_path / "sim" / name).write_text((shader_source.SHADER_ROOT / "sim" / name).read_text())
    (tmp_path / "test_sdf.comp").write_text(KERNEL)
    defines = {**sim_defines(), **sdf.sdf_defines()}
    defines.setdefault("HP_SIM_SSBO_SDF", 14)
    stage = shader_source.build_stage("test_sdf.comp", 430, defines, root=tmp_path)
    assert "sim_sdf_collide" in stage.source and "#define HP_SIM_SDF_HEADER 20" in stage.source

    v, t = head_mesh(24, 48)
    head = sdf.sdf_from_triangles(v, t, resolution=24, padding=0.03)
    box = sdf.sdf_from_triangles(*box_mesh((0.1, 0.05, 0.08)), resolution=20, padding=0.05)
    _, to_local = transform(scale=(1.2, 0.9, 1.1), shift=(0.02, 0.0, -0.01))
    first = sdf.gpu_record(head, np.eye(4))
    records = np.concatenate([first, sdf.gpu_record(box, to_local)])
    rng = np.random.default_rng(8)
    x = rng.uniform(-0.25, 0.25, (4096, 3)).astype(np.float32)
    x_prev = (x + rng.normal(scale=0.01, size=x.shape)).astype(np.float32)
    a, b, r0, r1 = np.float32([0.02, -0.01, 0.0]), np.float32([-0.05, 0.1, 0.03]), 0.06, 0.02
    radius, friction, margin = 0.01, 0.4, 0.005

    ctx = gpu.ctx
    gpu.make_current()
    program = ctx.compute_shader(stage.source)
    values = dict(test_count=len(x), test_second=len(first), test_radius=radius, test_friction=friction,
                  test_margin=margin, test_a=(*a, r0), test_b=(*b, r1))
    for name, value in values.items():
        program[name].value = value
    buffers = [ctx.buffer(records.tobytes()), ctx.buffer(np.stack([np.c_[x, np.ones(len(x))], np.c_[x_prev, np.ones(len(x))]],
                                                                  1).astype(np.float32).tobytes()),
               ctx.buffer(reserve=len(x) * 6 * 16)]
    for buffer, binding in zip(buffers, (int(defines["HP_SIM_SSBO_SDF"]), 15, 16)):
        buffer.bind_to_storage_buffer(binding)
    program.run((len(x) + 63) // 64)
    out = np.frombuffer(buffers[2].read(), np.float32).reshape(len(x), 6, 4)
    for buffer in buffers:
        buffer.release()
    program.release()

    def close(gpu_value, reference, scale):
        assert np.isfinite(gpu_value).all()
        assert np.abs(gpu_value - reference).max() <= 1e-5 * scale
    d, g = sdf.sample(head, x)
    close(out[:, 0, 0], d, 0.25), close(out[:, 0, 1:], g, 1.0)
    d, g = sdf.sample_transformed(box, to_local, x)
    close(out[:, 1, 0], d, 0.25), close(out[:, 1, 1:], g, 1.5)
    close(out[:, 2, :3], sdf.collide_sdf(x, x_prev, box, radius, friction, world_to_local=to_local)[0], 0.25)
    assert (out[:, 2, 3] == len(records)).all()
    d, n = capsules.capsule_distance(x, a, b, r0, r1)
    close(out[:, 3, 0], d, 0.25), close(out[:, 3, 1:], n, 1.0)
    close(out[:, 4, :3], capsules.collide_capsules(x, x_prev, [[*a, r0, *b, r1]], friction, margin)[0], 0.25)
    d, n = capsules.capsule_distance(x, a, a, 0.5, 0.2)
    close(out[:, 5, 0], d, 0.25), close(out[:, 5, 1:], n, 1.0)
    touched = sdf.sample_transformed(box, to_local, x)[0] < radius
    assert touched.sum() > 50 and (capsules.capsule_distance(x, a, b, r0, r1)[0] < margin).sum() > 50
