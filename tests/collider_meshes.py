"""Collider meshes for the collision tests: boxes and a head (a sphere with a nose and a neck
cylinder: star-shaped about its centre, so a UV-sphere grid of rays makes it a closed,
outward-wound mesh, concave where the nose and the neck meet the skull), as vertices and
outward (counter-clockwise from outside) triangles."""
import math

import numpy as np


def box_mesh(half=(0.5, 0.5, 0.5), rotation=np.eye(3), centre=(0.0, 0.0, 0.0)):
    """A box's 8 corners and 12 outward (counter-clockwise from outside) triangles."""
    corners = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float) * half
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tris = [t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))]
    return corners @ np.asarray(rotation).T + centre, np.array(tris)


def radial_mesh(radius_of, n_lat=24, n_lon=48):
    """The surface r(d) d over unit directions d on a UV-sphere grid (poles included)."""
    polar = np.linspace(0.0, math.pi, n_lat + 1)[1:-1]
    azimuth = np.linspace(0.0, 2 * math.pi, n_lon, endpoint=False)
    p, a = np.meshgrid(polar, azimuth, indexing="ij")
    dirs = np.concatenate([[[0, 0, 1.0]], np.stack([np.sin(p) * np.cos(a), np.sin(p) * np.sin(a), np.cos(p)],
                                                     -1).reshape(-1, 3), [[0, 0, -1.0]]])
    ring = lambda i, j: 1 + i * n_lon + j % n_lon                      # noqa: E731
    tris = [(0, ring(0, j), ring(0, j + 1)) for j in range(n_lon)]
    for i in range(n_lat - 2):
        for j in range(n_lon):
            tris += [(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)), (ring(i, j), ring(i + 1, j + 1), ring(i, j + 1))]
    last = len(dirs) - 1
    tris += [(last, ring(n_lat - 2, j + 1), ring(n_lat - 2, j)) for j in range(n_lon)]
    return dirs * radius_of(dirs)[:, None], np.array(tris)


def head_radius(d, skull=0.1, nose=((0.1, 0.0, 0.0), 0.03), neck=(0.045, 0.2)):
    """The union of the skull sphere, a nose sphere and a neck cylinder (z from -length to 0),
    along each unit ray ``d`` from the centre."""
    centre, rho = np.asarray(nose[0]), nose[1]
    along = d @ centre
    disc = along * along - centre @ centre + rho * rho
    t_nose = np.where(disc >= 0, along + np.sqrt(np.maximum(disc, 0)), 0.0)
    across = np.hypot(d[:, 0], d[:, 1])
    down = -d[:, 2]
    t_neck = np.where(down > 0, np.minimum(neck[0] / np.maximum(across, 1e-12), neck[1] / np.maximum(down, 1e-12)), 0.0)
    return np.maximum(np.maximum(skull, t_nose), t_neck)


def head_mesh(n_lat=50, n_lon=100):
    return radial_mesh(head_radius, n_lat, n_lon)
