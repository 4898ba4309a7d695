#!/usr/bin/env python3
"""Derive and check the primitive collision geometry of ARCADE's embedded Fetch description.

ARCADE ships its own Fetch URDF (crates/arcade-core/assets/fetch.urdf) whose collision and visual
geometry is made of boxes, cylinders and spheres only, so that it carries no mesh files. This script
computes those primitives from the robot's collision meshes (which the user supplies; they are not
part of ARCADE) and checks that a URDF's primitives cover the meshes.

Usage
  derive_fetch_collision.py MESH_DIR [--emit] [--pad M] [--max-prims N] [--links A,B] [--write URDF]
        fit primitives for every link (or the listed ones), print them; with --emit print the
        <collision>/<visual> XML of each link; with --write replace the <collision> elements of
        those links in URDF (and the comment above them: count and union / hull volume ratio),
        keeping everything else (kinematics, inertials, visuals)
  derive_fetch_collision.py --check URDF MESH_DIR
        check that every sampled point of every link's mesh (vertices, triangle centroids, edge
        midpoints, random surface points, random interior points) lies inside the union of that
        link's <collision> primitives; print hull volume, primitive volume, union volume (Monte
        Carlo, where a link has several primitives) and the union / hull ratio per link;
        also check that every inertia is physically valid (positive definite, triangle inequality)
  derive_fetch_collision.py --fk URDF FK_REFERENCE_JSON
        forward kinematics of URDF (numpy) against reference poses
  derive_fetch_collision.py --compare URDF REFERENCE_URDF
        list every difference in joints (type, parent, child, origin, axis, limit, dynamics) and
        inertials (mass, origin, inertia) between two URDFs

MESH_DIR is the `meshes` folder of the fetch_description package (ZebraDevs/fetch_ros, tag 0.8.3):
binary STL, metres, link frame. Exit status: 0 when everything checked passes, 1 otherwise.

Method (derive)
  For a link, the mesh triangles (moved by the collision origin of the official description) are the
  input. A single primitive is fitted by trying: the axis-aligned box; oriented boxes (one face flush
  with each hull face, rotating calipers in that plane, and the principal axes; the best of them
  refined by a local search over small rotations); cylinders along the
  link's x, y and z axes, along the principal axes and along a locally optimised axis (radius from the
  exact smallest enclosing circle, Welzl); the exact smallest enclosing sphere (Welzl). The smallest
  volume wins, except that an axis-aligned shape wins over a rotated one that is less than 2 % smaller
  (tessellation noise otherwise tilts boxes by fractions of a degree), and a rotated shape drops the
  small (< 0.05 rad) angles of its rpy where that costs less than 1 % of its volume.
  One primitive is too loose around most links (rounded housings, tapered or slanted bodies: 1.2 to
  1.7 x the hull volume), so a link may get up to --max-prims (default 8) primitives, each fitted as
  above to one part of the mesh:
  - base_link, torso_lift_link and gripper_link (meshes that are not convex, or not box-like) are cut
    greedily, at most 3 parts: the mesh is cut by a plane normal to x, y or z, each part gets its own
    primitive, and the cut is kept if it lowers the total volume by at least 5 %; the part whose cut
    gains most is cut next.
  - every other link is cut into k slabs of equal thickness by parallel planes normal to x, y, z or a
    principal axis of its mesh; for each k = 2..--max-prims the direction with the least total volume
    of quickly fitted primitives (aligned box, principal-axes box, cylinders along x, y, z and along
    the slab normal, sphere) is taken, and a k is kept only where it lowers the total by at least 3 %
    per extra primitive against the k kept so far (no further slabs once the total is within 6 % of
    the hull volume). The kept slabs then get the full fit.
  In both, the triangles are clipped at each plane, so every part keeps the cut's section points;
  because every clipped part and its section lie inside that part's convex primitive, the union
  covers the whole solid, not just the vertices (--check verifies it by sampling).
  Finally every primitive is padded by --pad (default 1 mm) and rounded outwards to 0.1 mm: centres are
  rounded first and the sizes recomputed from the rounded pose, so the printed numbers are the ones
  that cover.
"""

import argparse
import json
import math
import os
import re
import struct
import sys
import xml.etree.ElementTree as ET

import numpy as np

try:
    from scipy.spatial import ConvexHull
except ImportError:  # pragma: no cover
    sys.exit("derive_fetch_collision.py needs scipy (pip install scipy)")

# Which mesh each link's collision geometry must cover, and the collision origin (xyz) the official
# description applies to it. Facts of fetch_description 0.8.3: the official collision element of each
# link. Where the link also has an STL visual mesh (wheels, bellows), it is covered too.
LINK_MESHES = {
    "base_link": [("base_link_collision.STL", (0, 0, 0))],
    "r_wheel_link": [("r_wheel_link_collision.STL", (0, 0, 0)), ("r_wheel_link.STL", (0, 0, 0))],
    "l_wheel_link": [("l_wheel_link_collision.STL", (0, 0, 0)), ("l_wheel_link.STL", (0, 0, 0))],
    "torso_lift_link": [("torso_lift_link_collision.STL", (0, 0, 0))],
    "head_pan_link": [("head_pan_link_collision.STL", (0, 0, 0))],
    "head_tilt_link": [("head_tilt_link_collision.STL", (0, 0, 0))],
    "shoulder_pan_link": [("shoulder_pan_link_collision.STL", (0, 0, 0))],
    "shoulder_lift_link": [("shoulder_lift_link_collision.STL", (0, 0, 0))],
    "upperarm_roll_link": [("upperarm_roll_link_collision.STL", (0, 0, 0))],
    "elbow_flex_link": [("elbow_flex_link_collision.STL", (0, 0, 0))],
    "forearm_roll_link": [("forearm_roll_link_collision.STL", (0, 0, 0))],
    "wrist_flex_link": [("wrist_flex_link_collision.STL", (0, 0, 0))],
    "wrist_roll_link": [("wrist_roll_link_collision.STL", (0, 0, 0))],
    "gripper_link": [("gripper_link.STL", (0, 0, 0))],
    "r_gripper_finger_link": [("r_gripper_finger_link.STL", (0, 0.101425, 0))],
    "l_gripper_finger_link": [("l_gripper_finger_link.STL", (0, -0.101425, 0))],
    "bellows_link": [("bellows_link_collision.STL", (0, 0, 0)), ("bellows_link.STL", (0, 0, 0))],
    "bellows_link2": [("bellows_link_collision.STL", (0, 0, 0)), ("bellows_link.STL", (0, 0, 0))],
    "estop_link": [("estop_link.STL", (0, 0, 0))],
    "laser_link": [("laser_link.STL", (0, 0, 0))],
    "torso_fixed_link": [("torso_fixed_link.STL", (0, 0, 0))],
}

# Colours of the primitive visuals (ARCADE's own palette).
COLOURS = {
    "arcade_dark": "0.30 0.31 0.33 1",
    "arcade_blue": "0.15 0.45 0.75 1",
    "arcade_light": "0.88 0.88 0.86 1",
    "arcade_black": "0.08 0.08 0.08 1",
    "arcade_red": "0.80 0.05 0.05 1",
}
LINK_COLOUR = {
    "base_link": "arcade_dark", "r_wheel_link": "arcade_black", "l_wheel_link": "arcade_black",
    "torso_lift_link": "arcade_light", "head_pan_link": "arcade_dark", "head_tilt_link": "arcade_blue",
    "shoulder_pan_link": "arcade_light", "shoulder_lift_link": "arcade_blue",
    "upperarm_roll_link": "arcade_light", "elbow_flex_link": "arcade_blue",
    "forearm_roll_link": "arcade_light", "wrist_flex_link": "arcade_blue",
    "wrist_roll_link": "arcade_light", "gripper_link": "arcade_dark",
    "r_gripper_finger_link": "arcade_dark", "l_gripper_finger_link": "arcade_dark",
    "bellows_link": "arcade_black", "bellows_link2": "arcade_black", "estop_link": "arcade_red",
    "laser_link": "arcade_dark", "torso_fixed_link": "arcade_blue",
}

ALIGN_PREFERENCE = 0.02  # an axis-aligned shape wins over a rotated one less than 2 % smaller
# Links whose meshes are not convex (or not box-like): cut greedily by planes normal to x, y or z
# into at most 3 parts (the method of the first single-primitive derivation). The other links are
# cut into slabs (decompose_slabs).
CUT_LINKS = {"base_link", "torso_lift_link", "gripper_link"}

SPLIT_GAIN = 0.03  # each extra primitive must lower the total primitive volume by 3 %
CUT_GAIN = 0.05  # a greedy cut (base, torso, gripper) must lower the total volume by 5 %
TIGHT_ENOUGH = 1.06  # no further cuts once the primitives' volume is within 6 % of the hull's
SIMPLIFY_COST = 0.01  # a rotated shape loses its small tilts (< 0.05 rad) where that costs < 1 %
GRID = 1e-4  # printed values are multiples of 0.1 mm


# ----------------------------------------------------------------------------------------------
# STL reading
# ----------------------------------------------------------------------------------------------
def read_stl(path):
    """Triangles of an STL file as an (N, 3, 3) float64 array (binary STL; ASCII as a fallback)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * count:
            record = np.dtype([("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            tris = np.frombuffer(data, dtype=record, count=count, offset=84)["v"]
            return tris.astype(np.float64)
    text = data.decode("ascii", errors="replace")
    if not text.lstrip().startswith("solid"):
        raise ValueError(f"{path}: neither binary nor ASCII STL")
    verts = [
        [float(x) for x in line.split()[1:4]]
        for line in text.splitlines()
        if line.strip().startswith("vertex")
    ]
    if not verts or len(verts) % 3:
        raise ValueError(f"{path}: malformed ASCII STL")
    return np.asarray(verts, dtype=np.float64).reshape(-1, 3, 3)


def link_triangles(link, mesh_dir):
    parts = []
    for fname, xyz in LINK_MESHES[link]:
        tris = read_stl(os.path.join(mesh_dir, fname))
        parts.append(tris + np.asarray(xyz, dtype=np.float64))
    return np.concatenate(parts, axis=0)


def mesh_volume(tris):
    """Signed volume enclosed by a triangle soup (exact for a closed, consistently oriented mesh)."""
    return float(np.einsum("ij,ij->i", tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum() / 6.0)


def hull_of(points):
    try:
        return ConvexHull(points)
    except Exception:
        return ConvexHull(points, qhull_options="QJ")


def hull_points(points):
    """Vertices of the convex hull (all points if the hull is degenerate)."""
    points = np.unique(np.round(points, 12), axis=0)
    if len(points) < 5:
        return points
    try:
        return points[ConvexHull(points).vertices]
    except Exception:
        return points


def hull_points_2d(q):
    q = np.unique(np.round(q, 12), axis=0)
    if len(q) < 4:
        return q
    try:
        return q[ConvexHull(q).vertices]
    except Exception:
        return q


# ----------------------------------------------------------------------------------------------
# Rotations
# ----------------------------------------------------------------------------------------------
def rpy_to_matrix(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R):
    pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
    if abs(abs(pitch) - math.pi / 2) < 1e-9:  # gimbal lock: put everything in yaw
        yaw = math.atan2(-R[0, 1], R[1, 1])
        return (0.0, pitch, yaw)
    return (math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0]))


def frame_with_z(axis):
    """A rotation whose third column is the unit vector `axis` (URDF cylinders lie along local z)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    for ref, R in (((1, 0, 0), rpy_to_matrix((0, math.pi / 2, 0))),
                   ((0, 1, 0), rpy_to_matrix((-math.pi / 2, 0, 0))),
                   ((0, 0, 1), np.eye(3))):
        if np.allclose(np.abs(a), ref, atol=1e-12):
            return R if a @ np.asarray(ref) > 0 else R @ np.diag([1.0, -1.0, -1.0])
    helper = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(helper, a)
    u /= np.linalg.norm(u)
    return np.column_stack([u, np.cross(a, u), a])


def is_axis_aligned(R, tol=1e-9):
    return bool(np.all(np.isclose(np.abs(R), 0, atol=tol) | np.isclose(np.abs(R), 1, atol=tol)))


# ----------------------------------------------------------------------------------------------
# Smallest enclosing circle / sphere (incremental Welzl)
# ----------------------------------------------------------------------------------------------
def _circle_two(a, b):
    c = (a + b) / 2
    return c, float(np.linalg.norm(a - c))


def _circle_three(a, b, c):
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-18:
        best = max((_circle_two(p, q) for p, q in ((a, b), (a, c), (b, c))), key=lambda t: t[1])
        return best
    aa, bb, cc = a @ a, b @ b, c @ c
    ux = (aa * (b[1] - c[1]) + bb * (c[1] - a[1]) + cc * (a[1] - b[1])) / d
    uy = (aa * (c[0] - b[0]) + bb * (a[0] - c[0]) + cc * (b[0] - a[0])) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(a - centre))


def min_circle(q, seed=0):
    q = hull_points_2d(np.asarray(q, dtype=np.float64))
    q = q[np.random.default_rng(seed).permutation(len(q))]
    eps = 1e-12
    c, r = q[0].copy(), 0.0
    for i in range(1, len(q)):
        if np.linalg.norm(q[i] - c) <= r + eps:
            continue
        c, r = q[i].copy(), 0.0
        for j in range(i):
            if np.linalg.norm(q[j] - c) <= r + eps:
                continue
            c, r = _circle_two(q[i], q[j])
            for k in range(j):
                if np.linalg.norm(q[k] - c) <= r + eps:
                    continue
                c, r = _circle_three(q[i], q[j], q[k])
    return c, float(np.max(np.linalg.norm(q - c, axis=1)))


def _sphere_three(a, b, c):
    ab, ac = b - a, c - a
    n = np.cross(ab, ac)
    nn = n @ n
    if nn < 1e-24:
        return max(((_sphere_two(p, q)) for p, q in ((a, b), (a, c), (b, c))), key=lambda t: t[1])
    centre = a + (np.cross(n, ab) * (ac @ ac) + np.cross(ac, n) * (ab @ ab)) / (2 * nn)
    return centre, float(np.linalg.norm(a - centre))


def _sphere_two(a, b):
    c = (a + b) / 2
    return c, float(np.linalg.norm(a - c))


def _sphere_four(a, b, c, d):
    A = 2 * np.array([b - a, c - a, d - a])
    rhs = np.array([b @ b - a @ a, c @ c - a @ a, d @ d - a @ a])
    if abs(np.linalg.det(A)) < 1e-18:
        return max((_sphere_three(*t) for t in ((a, b, c), (a, b, d), (a, c, d), (b, c, d))),
                   key=lambda t: t[1])
    centre = np.linalg.solve(A, rhs)
    return centre, float(np.linalg.norm(a - centre))


def min_sphere(p, seed=0):
    p = hull_points(np.asarray(p, dtype=np.float64))
    p = p[np.random.default_rng(seed).permutation(len(p))]
    eps = 1e-12
    c, r = p[0].copy(), 0.0
    for i in range(1, len(p)):
        if np.linalg.norm(p[i] - c) <= r + eps:
            continue
        c, r = p[i].copy(), 0.0
        for j in range(i):
            if np.linalg.norm(p[j] - c) <= r + eps:
                continue
            c, r = _sphere_two(p[i], p[j])
            for k in range(j):
                if np.linalg.norm(p[k] - c) <= r + eps:
                    continue
                c, r = _sphere_three(p[i], p[j], p[k])
                for m in range(k):
                    if np.linalg.norm(p[m] - c) <= r + eps:
                        continue
                    c, r = _sphere_four(p[i], p[j], p[k], p[m])
    return c, float(np.max(np.linalg.norm(p - c, axis=1)))


# ----------------------------------------------------------------------------------------------
# Primitives
# ----------------------------------------------------------------------------------------------
class Prim:
    """kind 'box' (half = half extents), 'cylinder' (half = (r, r, half length), local z = axis),
    'sphere' (half = (r, r, r)); pose centre + rotation R (columns = local axes in the link frame)."""

    def __init__(self, kind, centre, R, half, note=""):
        self.kind, self.centre, self.R = kind, np.asarray(centre, float), np.asarray(R, float)
        self.half, self.note = np.asarray(half, float), note

    @property
    def volume(self):
        hx, hy, hz = self.half
        if self.kind == "box":
            return 8 * hx * hy * hz
        if self.kind == "cylinder":
            return math.pi * hx * hx * 2 * hz
        return 4 / 3 * math.pi * hx ** 3

    def margin(self, X):
        """Depth of each point inside the primitive (negative: outside)."""
        local = (np.asarray(X) - self.centre) @ self.R
        if self.kind == "box":
            return np.min(self.half - np.abs(local), axis=1)
        if self.kind == "cylinder":
            return np.minimum(self.half[0] - np.hypot(local[:, 0], local[:, 1]),
                              self.half[2] - np.abs(local[:, 2]))
        return self.half[0] - np.linalg.norm(local, axis=1)

    def describe(self):
        if self.kind == "box":
            size = " ".join(f"{2 * h:.4f}" for h in self.half)
            shape = f"box {size}"
        elif self.kind == "cylinder":
            shape = f"cylinder r={self.half[0]:.4f} L={2 * self.half[2]:.4f} axis={np.round(self.R[:, 2], 4)}"
        else:
            shape = f"sphere r={self.half[0]:.4f}"
        return f"{shape} at {np.round(self.centre, 4)}  ({self.volume * 1e3:.4f} L)"


def fit_box_aligned(P):
    lo, hi = P.min(0), P.max(0)
    return Prim("box", (lo + hi) / 2, np.eye(3), (hi - lo) / 2, "aabb")


def _box_in_frame(P, R, note):
    if is_axis_aligned(R):
        return fit_box_aligned(P)
    local = P @ R
    lo, hi = local.min(0), local.max(0)
    return Prim("box", R @ ((lo + hi) / 2), R, (hi - lo) / 2, note)


def fit_box_pca(P):
    centred = P - P.mean(0)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    R = vecs.copy()
    if np.linalg.det(R) < 0:
        R[:, 0] *= -1
    return _box_in_frame(P, R, "pca")


def fit_boxes_oriented(P):
    """Oriented boxes: principal axes, and for each hull face normal the min-area rectangle."""
    H = hull_points(P)
    out = []
    centred = H - H.mean(0)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    R = vecs.copy()
    if np.linalg.det(R) < 0:
        R[:, 0] *= -1
    out.append(_box_in_frame(H, R, "pca"))
    if len(H) < 5:
        return out
    hull = hull_of(H)
    normals = np.unique(np.round(hull.equations[:, :3], 6), axis=0)
    best = None
    for n in normals:
        n = n / np.linalg.norm(n)
        Rn = frame_with_z(n)
        u, v = Rn[:, 0], Rn[:, 1]
        q = hull_points_2d(np.column_stack([H @ u, H @ v]))
        if len(q) < 3:
            continue
        edges = np.roll(q, -1, axis=0) - q
        ang = np.unique(np.round(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), math.pi / 2), 9))
        c, s = np.cos(ang), np.sin(ang)
        x = q[:, 0][None, :] * c[:, None] + q[:, 1][None, :] * s[:, None]
        y = -q[:, 0][None, :] * s[:, None] + q[:, 1][None, :] * c[:, None]
        area = (x.max(1) - x.min(1)) * (y.max(1) - y.min(1))
        k = int(np.argmin(area))
        depth = (H @ n).max() - (H @ n).min()
        vol = area[k] * depth
        if best is None or vol < best[0]:
            e1 = c[k] * u + s[k] * v
            e2 = np.cross(n, e1)
            best = (vol, np.column_stack([e1, e2, n]))
    if best is not None:
        out.append(_box_in_frame(H, best[1], "face-flush"))
    start = min(out, key=lambda b: b.volume)
    out.append(_refine_box(H, start.R))
    return out


def _axis_angle(w):
    angle = float(np.linalg.norm(w))
    if angle < 1e-15:
        return np.eye(3)
    k = w / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _refine_box(H, R0):
    """Compass search on a small rotation applied to R0, minimising the box volume."""

    def vol(w):
        local = H @ (R0 @ _axis_angle(w))
        return float(np.prod(local.max(0) - local.min(0)))

    w, step = np.zeros(3), 0.05
    best_v = vol(w)
    while step > 1e-6:
        improved = False
        for i in range(3):
            for sign in (1, -1):
                cand = w.copy()
                cand[i] += sign * step
                v = vol(cand)
                if v < best_v - 1e-18:
                    w, best_v, improved = cand, v, True
        if not improved:
            step /= 2
    return _box_in_frame(H, R0 @ _axis_angle(w), "obb-opt")


def fit_cylinder(P, axis, note):
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    snapped = np.where(np.abs(axis) < 1e-9, 0.0, axis)
    R = frame_with_z(snapped / np.linalg.norm(snapped))
    local = P @ R
    c2, r = min_circle(local[:, :2])
    z0, z1 = local[:, 2].min(), local[:, 2].max()
    centre_local = np.array([c2[0], c2[1], (z0 + z1) / 2])
    return Prim("cylinder", R @ centre_local, R, (r, r, (z1 - z0) / 2), note)


def fit_cylinders(P, full=True):
    H = hull_points(P)
    out = [fit_cylinder(H, a, f"cyl-{n}") for n, a in zip("xyz", np.eye(3))]
    if not full:
        return out
    centred = H - H.mean(0)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    out += [fit_cylinder(H, vecs[:, i], "cyl-pca") for i in range(3)]
    start = min(out, key=lambda p: p.volume)
    axis = start.R[:, 2]
    theta, phi = math.acos(max(-1.0, min(1.0, axis[2]))), math.atan2(axis[1], axis[0])

    def vol(angles):
        t, f = angles
        a = np.array([math.sin(t) * math.cos(f), math.sin(t) * math.sin(f), math.cos(t)])
        return fit_cylinder(H, a, "").volume

    best, step = np.array([theta, phi]), 0.05
    best_v = vol(best)
    while step > 1e-5:  # compass search on the axis direction
        improved = False
        for d in ((step, 0), (-step, 0), (0, step), (0, -step)):
            cand = best + np.array(d)
            v = vol(cand)
            if v < best_v - 1e-15:
                best, best_v, improved = cand, v, True
        if not improved:
            step /= 2
    t, f = best
    a = np.array([math.sin(t) * math.cos(f), math.sin(t) * math.sin(f), math.cos(t)])
    out.append(fit_cylinder(H, a, "cyl-opt"))
    return out


def fit_sphere(P):
    c, r = min_sphere(P)
    return Prim("sphere", c, np.eye(3), (r, r, r), "sphere")


def best_primitive(P, full=True, axis=None):
    """The least-volume primitive around P (full: with oriented boxes and optimised cylinder axes;
    else the quick candidates, plus a cylinder along `axis` where given)."""
    P = hull_points(np.asarray(P, dtype=np.float64))
    cands = [fit_box_aligned(P)] + fit_cylinders(P, full) + [fit_sphere(P)]
    if axis is not None:
        cands.append(fit_cylinder(P, axis, "cyl-slab"))
    if full:
        cands += fit_boxes_oriented(P)
    else:
        cands.append(fit_box_pca(P))
    aligned = [c for c in cands if c.kind == "sphere" or is_axis_aligned(c.R)]
    best = min(cands, key=lambda c: c.volume)
    best_aligned = min(aligned, key=lambda c: c.volume)
    if best_aligned.volume <= best.volume * (1 + ALIGN_PREFERENCE):
        return best_aligned
    return simplify_rotation(P, best) if full else best


def simplify_rotation(P, prim, small=0.05, cost=SIMPLIFY_COST):
    """Zero the small angles of a rotated primitive's rpy where that costs under `cost` in volume."""
    rpy, _ = canonical_rpy(prim)
    idx = [i for i, a in enumerate(rpy) if 0 < abs(a) < small]
    if prim.kind == "cylinder":  # rpy = (0, pitch, yaw): also try an axis in the xy plane
        idx = [i for i in (1, 2) if 0 < abs(rpy[i]) < small]
        if 0 < abs(rpy[1] - math.pi / 2) < small:
            idx.append("level")
    best = prim
    for mask in range(1, 2 ** len(idx)):
        chosen = [idx[b] for b in range(len(idx)) if mask >> b & 1]
        new = list(rpy)
        for c in chosen:
            if c == "level":
                new[1] = math.pi / 2
            else:
                new[c] = 0.0
        R = rpy_to_matrix(new)
        cand = (_box_in_frame(P, R, prim.note + "-simplified") if prim.kind == "box"
                else fit_cylinder(P, R[:, 2], prim.note + "-simplified"))
        if cand.volume <= prim.volume * (1 + cost) and (
                best is prim or len(chosen) > best.simplified or
                (len(chosen) == best.simplified and cand.volume < best.volume)):
            cand.simplified = len(chosen)
            best = cand
    return best


# ----------------------------------------------------------------------------------------------
# Cutting a link's mesh into parts
# ----------------------------------------------------------------------------------------------
def clip_triangles(tris, normal, s):
    """Split triangles by the plane x . normal = s into the pieces on each side (as triangles)."""
    d = tris @ np.asarray(normal, dtype=np.float64) - s
    left = np.all(d <= 0, axis=1)
    right = np.all(d >= 0, axis=1)
    cross = ~(left | right)
    L, R = [tris[left]], [tris[right]]
    for tri, dd in zip(tris[cross], d[cross]):
        for keep, out in ((lambda x: x <= 0, L), (lambda x: x >= 0, R)):
            poly = []
            for i in range(3):
                a, b, da, db = tri[i], tri[(i + 1) % 3], dd[i], dd[(i + 1) % 3]
                if keep(da):
                    poly.append(a)
                if (da < 0 < db) or (db < 0 < da):
                    poly.append(a + (b - a) * (da / (da - db)))
            for k in range(1, len(poly) - 1):
                out.append(np.array([[poly[0], poly[k], poly[k + 1]]]))
    return np.concatenate(L, axis=0), np.concatenate(R, axis=0)


def _side_points(verts, edges_a, edges_b, normal, s):
    dv = verts @ normal - s
    da, db = edges_a @ normal - s, edges_b @ normal - s
    m = da * db < 0
    t = (da[m] / (da[m] - db[m]))[:, None]
    section = edges_a[m] + (edges_b[m] - edges_a[m]) * t
    return (np.concatenate([verts[dv <= 0], section]), np.concatenate([verts[dv >= 0], section]))


def best_cut(tris):
    """The cut normal to x, y or z with the smallest total volume of two (fast-fitted) primitives."""
    verts = np.unique(tris.reshape(-1, 3), axis=0)
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]], axis=0)
    ea, eb = e[:, 0], e[:, 1]
    best = None

    def total(normal, s):
        lp, rp = _side_points(verts, ea, eb, normal, s)
        if len(lp) < 4 or len(rp) < 4:
            return math.inf
        return best_primitive(lp, full=False).volume + best_primitive(rp, full=False).volume

    for normal in np.eye(3):
        proj = verts @ normal
        lo, hi = proj.min(), proj.max()
        span = hi - lo
        grid = np.linspace(lo + 0.03 * span, hi - 0.03 * span, 25)
        vals = [total(normal, s) for s in grid]
        k = int(np.argmin(vals))
        step = grid[1] - grid[0]
        for s in np.linspace(grid[k] - step, grid[k] + step, 9):
            v = total(normal, s)
            if v < vals[k]:
                vals[k], grid[k] = v, s
        if best is None or vals[k] < best[0]:
            best = (vals[k], normal, float(grid[k]))
    return best


def decompose_cuts(tris, max_prims):
    """Cut greedily while a cut (searched with fast fits, judged with full fits) gains enough."""
    parts = [tris]
    fits = [best_primitive(tris.reshape(-1, 3))]
    options = [None]  # per part: (gain, left, right, fit left, fit right), computed once

    def option(part, fit):
        cut = best_cut(part)
        if cut is None or cut[0] == math.inf:
            return (-math.inf, None, None, None, None)
        left, right = clip_triangles(part, cut[1], cut[2])
        fl, fr = best_primitive(left.reshape(-1, 3)), best_primitive(right.reshape(-1, 3))
        return (fit.volume - fl.volume - fr.volume, left, right, fl, fr)

    while len(parts) < max_prims:
        for i in range(len(parts)):
            if options[i] is None:
                options[i] = option(parts[i], fits[i])
        i = max(range(len(parts)), key=lambda k: options[k][0])
        gain, left, right, fl, fr = options[i]
        if gain < CUT_GAIN * sum(f.volume for f in fits):
            break
        parts[i:i + 1], fits[i:i + 1], options[i:i + 1] = [left, right], [fl, fr], [None, None]
    return parts


def cut_directions(verts):
    """Slab normals to try: the link axes x, y, z and the principal axes of the mesh (where they
    are more than about 5 degrees from every link axis)."""
    dirs = [np.eye(3)[i] for i in range(3)]
    H = hull_points(verts)
    centred = H - H.mean(0)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    for i in range(3):
        v = vecs[:, i] / np.linalg.norm(vecs[:, i])
        if all(abs(v @ d) < 0.996 for d in dirs):
            dirs.append(v)
    return dirs


def slab_parts(tris, normal, k):
    """The mesh cut into k slabs of equal thickness by planes normal to `normal`."""
    proj = tris.reshape(-1, 3) @ normal
    cuts = np.linspace(proj.min(), proj.max(), k + 1)[1:-1]
    parts, rest = [], tris
    for c in cuts:
        left, rest = clip_triangles(rest, normal, c)
        if len(left):
            parts.append(left)
    if len(rest):
        parts.append(rest)
    return parts


def decompose_slabs(tris, max_prims, gain_min=SPLIT_GAIN):
    """Cut the mesh into k = 1..max_prims slabs of equal thickness normal to a link or principal
    axis (the direction that gives the least total volume of fast-fitted primitives for that k).
    A larger k is taken only where it lowers the total by at least `gain_min` per extra primitive
    against the k taken so far, and k stops growing once the total is within TIGHT_ENOUGH of the
    hull volume. The slabs' clipped triangles keep their section points, so the convex primitive
    of each slab covers that slab of the solid, and the union covers the whole solid."""
    hull_v = hull_of(tris.reshape(-1, 3)).volume
    dirs = cut_directions(tris.reshape(-1, 3))

    def total(parts, normal):
        return sum(best_primitive(np.unique(p.reshape(-1, 3), axis=0), full=False,
                                  axis=normal).volume for p in parts)

    best_parts, best_total, best_k = [tris], best_primitive(tris.reshape(-1, 3), full=False).volume, 1
    for k in range(2, max_prims + 1):
        if best_total <= TIGHT_ENOUGH * hull_v:
            break
        cand = min(((total(parts, n), i, parts) for i, n in enumerate(dirs)
                    for parts in [slab_parts(tris, n, k)]), key=lambda c: (c[0], c[1]))
        if cand[0] <= best_total * (1 - gain_min * (k - best_k)):
            best_total, best_parts, best_k = cand[0], cand[2], k
    return best_parts


# ----------------------------------------------------------------------------------------------
# Padding and rounding
# ----------------------------------------------------------------------------------------------
def round_up(x):
    return math.ceil(x / GRID - 1e-9) * GRID


def round_rpy(rpy):
    """Multiples of pi/2 to 10 decimals, other angles to 1e-4 rad (the sizes are refitted after)."""
    out = []
    for a in rpy:
        nice = round(a / (math.pi / 2)) * (math.pi / 2)
        out.append(float(f"{nice:.10f}") if abs(a - nice) < 1e-9 else float(f"{a:.4f}"))
    return tuple(0.0 if a == 0 else a for a in out)


def _proper_signed_permutations():
    out = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        for signs in np.ndindex(2, 2, 2):
            P = np.zeros((3, 3))
            for col, (row, sgn) in enumerate(zip(perm, signs)):
                P[row, col] = -1.0 if sgn else 1.0
            if np.linalg.det(P) > 0:
                out.append(P)
    return out


def canonical_rpy(prim):
    """The simplest rpy for the primitive's shape (a box is symmetric under the 24 axis relabellings,
    a cylinder under rotation about and reversal of its axis), with the half extents to match."""
    if prim.kind == "sphere":
        return (0.0, 0.0, 0.0), prim.half
    if prim.kind == "box":
        P = max(_proper_signed_permutations(), key=lambda P: np.trace(prim.R @ P))
        half = np.abs(P.T) @ prim.half
        return round_rpy(matrix_to_rpy(prim.R @ P)), half
    a = prim.R[:, 2]
    if a[int(np.argmax(np.abs(a)))] < 0:
        a = -a
    pitch = math.acos(max(-1.0, min(1.0, a[2])))
    yaw = math.atan2(a[1], a[0]) if math.hypot(a[0], a[1]) > 1e-12 else 0.0
    return round_rpy((0.0, pitch, yaw)), prim.half


def finalize(prim, P, pad):
    """Pad, round the pose, recompute the sizes from the rounded pose and round them up."""
    rpy, _ = canonical_rpy(prim)
    R = rpy_to_matrix(rpy)
    centre = np.round(prim.centre / GRID) * GRID
    local = (P - centre) @ R
    if prim.kind == "box":
        half = [round_up(np.abs(local[:, i]).max() + pad) for i in range(3)]
    elif prim.kind == "cylinder":
        r = round_up(np.hypot(local[:, 0], local[:, 1]).max() + pad)
        half = [r, r, round_up(np.abs(local[:, 2]).max() + pad)]
    else:
        r = round_up(np.linalg.norm(local, axis=1).max() + pad)
        half = [r, r, r]
    out = Prim(prim.kind, centre, R, half, prim.note)
    out.rpy = rpy
    return out


def derive_link(link, mesh_dir, pad, max_prims, gain=SPLIT_GAIN):
    tris = link_triangles(link, mesh_dir)
    if link in CUT_LINKS:
        parts = decompose_cuts(tris, min(max_prims, 3))
    else:
        parts = decompose_slabs(tris, max_prims, gain) if max_prims > 1 else [tris]
    prims = []
    for part in parts:
        P = np.unique(part.reshape(-1, 3), axis=0)
        prims.append(finalize(best_primitive(P, full=True), P, pad))
    if len(prims) > 1:  # the parts were chosen with quick fits: keep them only if they still gain
        P = np.unique(tris.reshape(-1, 3), axis=0)
        single = finalize(best_primitive(P, full=True), P, pad)
        if single.volume <= sum(p.volume for p in prims):
            return [single]
    return prims


# ----------------------------------------------------------------------------------------------
# URDF I/O
# ----------------------------------------------------------------------------------------------
def fmt(x):
    s = f"{x:.10f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def geometry_xml(prim):
    if prim.kind == "box":
        return f'<box size="{fmt(2 * prim.half[0])} {fmt(2 * prim.half[1])} {fmt(2 * prim.half[2])}"/>'
    if prim.kind == "cylinder":
        return f'<cylinder radius="{fmt(prim.half[0])}" length="{fmt(2 * prim.half[2])}"/>'
    return f'<sphere radius="{fmt(prim.half[0])}"/>'


def link_geometry_xml(link, prims, indent="    "):
    colour = LINK_COLOUR.get(link, "arcade_dark")
    lines = []
    for tag in ("visual", "collision"):
        for p in prims:
            xyz = " ".join(fmt(v) for v in p.centre)
            rpy = " ".join(fmt(v) for v in p.rpy)
            lines.append(f"{indent}<{tag}>")
            lines.append(f'{indent}  <origin xyz="{xyz}" rpy="{rpy}"/>')
            lines.append(f"{indent}  <geometry>{geometry_xml(p)}</geometry>")
            if tag == "visual":
                lines.append(f'{indent}  <material name="{colour}"><color rgba="{COLOURS[colour]}"/></material>')
            lines.append(f"{indent}</{tag}>")
    return "\n".join(lines)


def collision_xml(prims, indent="    "):
    lines = []
    for p in prims:
        xyz = " ".join(fmt(v) for v in p.centre)
        rpy = " ".join(fmt(v) for v in p.rpy)
        lines += [f"{indent}<collision>", f'{indent}  <origin xyz="{xyz}" rpy="{rpy}"/>',
                  f"{indent}  <geometry>{geometry_xml(p)}</geometry>", f"{indent}</collision>"]
    return "\n".join(lines)


COVER_COMMENT = re.compile(r"( *)<!-- \d+ primitives? covering (.*?); [\d.]+ x its hull volume[^>]*-->\n")


def write_collisions(urdf, derived):
    """Replace the <collision> elements of each derived link in URDF (and the comment above them,
    which states the count and the union / hull volume ratio); everything else is kept."""
    with open(urdf) as f:
        text = f.read()
    for link, (prims, ratio) in derived.items():
        m = re.search(rf'<link name="{re.escape(link)}">.*?</link>', text, re.DOTALL)
        if m is None:
            raise ValueError(f"{urdf}: no link {link}")
        block = m.group(0)
        c = COVER_COMMENT.search(block)
        if c is None:
            raise ValueError(f"{urdf}: link {link} has no coverage comment")
        n = len(prims)
        comment = (f"{c.group(1)}<!-- {n} primitive{'s' if n > 1 else ''} covering {c.group(2)}; "
                   f"{ratio:.3f} x its hull volume (union) -->\n")
        body = re.sub(r" *<collision>.*?</collision>\n", "", block, flags=re.DOTALL)
        body = COVER_COMMENT.sub("", body)
        body = body.replace("  </link>", collision_xml(prims) + "\n  </link>")
        end = body.rfind("<inertial>")
        end = body.find("</inertial>", end) + len("</inertial>\n") if end >= 0 else body.find("\n") + 1
        body = body[:end] + comment + body[end:]
        text = text.replace(block, body)
    with open(urdf, "w") as f:
        f.write(text)


def _floats(s, n=3, default=0.0):
    if s is None:
        return tuple([default] * n)
    vals = tuple(float(v) for v in s.split())
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers, got {s!r}")
    return vals


def parse_origin(el):
    o = el.find("origin") if el is not None else None
    if o is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    return _floats(o.get("xyz")), _floats(o.get("rpy"))


def urdf_collisions(path):
    """{link: [Prim]} of a URDF's primitive collision elements (meshes are an error)."""
    root = ET.parse(path).getroot()
    out = {}
    for link in root.findall("link"):
        prims = []
        for col in link.findall("collision"):
            xyz, rpy = parse_origin(col)
            R = rpy_to_matrix(rpy)
            g = col.find("geometry")
            if g.find("box") is not None:
                size = _floats(g.find("box").get("size"))
                prims.append(Prim("box", xyz, R, [s / 2 for s in size]))
            elif g.find("cylinder") is not None:
                c = g.find("cylinder")
                r, length = float(c.get("radius")), float(c.get("length"))
                prims.append(Prim("cylinder", xyz, R, (r, r, length / 2)))
            elif g.find("sphere") is not None:
                r = float(g.find("sphere").get("radius"))
                prims.append(Prim("sphere", xyz, R, (r, r, r)))
            else:
                raise ValueError(f"{path}: link {link.get('name')} has a non-primitive collision")
        out[link.get("name")] = prims
    return out


# ----------------------------------------------------------------------------------------------
# Coverage check
# ----------------------------------------------------------------------------------------------
def winding_numbers(X, tris, chunk=32):
    """Generalised winding number of each point w.r.t. a triangle soup (1 inside, 0 outside)."""
    w = np.empty(len(X))
    for s in range(0, len(X), chunk):
        x = X[s:s + chunk, None, None, :]
        a, b, c = (tris[None, :, i, :] - x[:, :, 0, :] for i in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        det = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ptk,ptk->pt", a, b) * lc
               + np.einsum("ptk,ptk->pt", b, c) * la + np.einsum("ptk,ptk->pt", c, a) * lb)
        w[s:s + chunk] = np.arctan2(det, den).sum(axis=1) / (2 * math.pi)
    return w


def sample_points(tris, rng, n_surface=20000, n_box=3000):
    """Vertices, centroids, edge midpoints, random surface points, random interior points."""
    verts = tris.reshape(-1, 3)
    cents = tris.mean(axis=1)
    mids = np.concatenate([(tris[:, 0] + tris[:, 1]) / 2, (tris[:, 1] + tris[:, 2]) / 2,
                           (tris[:, 2] + tris[:, 0]) / 2])
    area = np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1) / 2
    idx = rng.choice(len(tris), size=n_surface, p=area / area.sum())
    u, v = rng.random(n_surface), rng.random(n_surface)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tris[idx]
    surf = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    lo, hi = verts.min(0), verts.max(0)
    box = lo + rng.random((n_box, 3)) * (hi - lo)
    inside = box[winding_numbers(box, tris) > 0.5]
    return {"vertex": verts, "centroid": cents, "edge-mid": mids, "surface": surf, "interior": inside}


def union_volume(prims, rng, n=400000):
    lo = np.min([p.centre - np.linalg.norm(p.half) for p in prims], axis=0)
    hi = np.max([p.centre + np.linalg.norm(p.half) for p in prims], axis=0)
    X = lo + rng.random((n, 3)) * (hi - lo)
    inside = np.zeros(n, bool)
    for p in prims:
        inside |= p.margin(X) >= 0
    return float(inside.mean() * np.prod(hi - lo))


def check_inertias(path):
    root = ET.parse(path).getroot()
    bad = []
    for link in root.findall("link"):
        inert = link.find("inertial")
        if inert is None:
            continue
        m = float(inert.find("mass").get("value"))
        a = {k: float(v) for k, v in inert.find("inertia").attrib.items()}
        I = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]],
                      [a["ixz"], a["iyz"], a["izz"]]])
        e = np.sort(np.linalg.eigvalsh(I))
        if not (m > 0 and e[0] > 0 and e[0] + e[1] >= e[2] * (1 - 1e-12)):
            bad.append(f"{link.get('name')}: mass {m}, principal moments {e}")
    return bad


def run_check(urdf, mesh_dir, verbose=True):
    rng = np.random.default_rng(20240611)
    cols = urdf_collisions(urdf)
    ok = True
    rows = []
    for link in LINK_MESHES:
        prims = cols.get(link)
        if not prims:
            print(f"FAIL {link}: no primitive collision geometry in {urdf}")
            ok = False
            continue
        tris = link_triangles(link, mesh_dir)
        samples = sample_points(tris, rng)
        n_out, n_all, min_margin = 0, 0, math.inf
        for kind, X in samples.items():
            depth = np.max([p.margin(X) for p in prims], axis=0)
            outside = int((depth < 0).sum())
            if outside:
                print(f"FAIL {link}: {outside} {kind} points outside the primitives "
                      f"(worst {-depth.min() * 1e3:.3f} mm)")
            n_out += outside
            n_all += len(X)
            min_margin = min(min_margin, float(depth.min()))
        hull_v = hull_of(tris.reshape(-1, 3)).volume
        mesh_v = abs(mesh_volume(read_stl(os.path.join(mesh_dir, LINK_MESHES[link][0][0]))))
        sum_v = sum(p.volume for p in prims)
        uni_v = union_volume(prims, rng) if len(prims) > 1 else sum_v
        kinds = "+".join(("cyl" if p.kind == "cylinder" else p.kind) for p in prims)
        rows.append((link, kinds, hull_v, mesh_v, sum_v, uni_v, uni_v / hull_v, min_margin, n_all, n_out))
        ok &= n_out == 0
    if verbose:
        w = max([15] + [len(r[1]) for r in rows])
        head = (f"{'link':22s} {'primitives':{w}s} {'hull L':>8s} {'mesh L':>8s} {'prims L':>8s} "
                f"{'union L':>8s} {'union/hull':>10s} {'min depth mm':>12s} {'points':>7s} {'outside':>7s}")
        print(head)
        print("-" * len(head))
        for r in rows:
            print(f"{r[0]:22s} {r[1]:{w}s} {r[2] * 1e3:8.3f} {r[3] * 1e3:8.3f} {r[4] * 1e3:8.3f} "
                  f"{r[5] * 1e3:8.3f} {r[6]:10.3f} {r[7] * 1e3:12.3f} {r[8]:7d} {r[9]:7d}")
        tot = [sum(r[i] for r in rows) for i in (2, 4, 5)]
        print(f"{'all links':22s} {'':{w}s} {tot[0] * 1e3:8.3f} {'':8s} {tot[1] * 1e3:8.3f} "
              f"{tot[2] * 1e3:8.3f} {tot[2] / tot[0]:10.3f}")
        print("(L = litres; mesh L = volume enclosed by the collision mesh; union by Monte Carlo, "
              "400k samples, where a link has several primitives; min depth = how deep the "
              "least-covered sampled point lies inside the union)")
    bad = check_inertias(urdf)
    for b in bad:
        print(f"FAIL inertia {b}")
    if not bad:
        print("inertias: every link has mass > 0 and a positive definite inertia satisfying the "
              "triangle inequality")
    ok &= not bad
    print("coverage check:", "PASS" if ok else "FAIL")
    return ok


# ----------------------------------------------------------------------------------------------
# Forward kinematics and comparison
# ----------------------------------------------------------------------------------------------
def parse_joints(path):
    root = ET.parse(path).getroot()
    joints = {}
    for j in root.findall("joint"):
        xyz, rpy = parse_origin(j)
        ax = j.find("axis")
        lim, dyn = j.find("limit"), j.find("dynamics")
        joints[j.get("name")] = {
            "type": j.get("type"),
            "parent": j.find("parent").get("link"),
            "child": j.find("child").get("link"),
            "xyz": xyz,
            "rpy": rpy,
            "axis": _floats(ax.get("xyz")) if ax is not None else None,
            "limit": {k: float(v) for k, v in lim.attrib.items()} if lim is not None else None,
            "dynamics": {k: float(v) for k, v in dyn.attrib.items()} if dyn is not None else None,
        }
    return joints


def parse_inertials(path):
    root = ET.parse(path).getroot()
    out = {}
    for link in root.findall("link"):
        inert = link.find("inertial")
        if inert is None:
            out[link.get("name")] = None
            continue
        xyz, rpy = parse_origin(inert)
        out[link.get("name")] = {
            "mass": float(inert.find("mass").get("value")),
            "xyz": xyz,
            "rpy": rpy,
            "inertia": {k: float(v) for k, v in inert.find("inertia").attrib.items()},
        }
    return out


def homogeneous(xyz, R):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, xyz
    return T


def fk(joints, q, target, fingers=0.0):
    by_child = {j["child"]: (name, j) for name, j in joints.items()}
    chain = []
    link = target
    while link in by_child:
        name, j = by_child[link]
        chain.append((name, j))
        link = j["parent"]
    T = np.eye(4)
    for name, j in reversed(chain):
        T = T @ homogeneous(j["xyz"], rpy_to_matrix(j["rpy"]))
        axis = np.asarray(j["axis"] if j["axis"] is not None else (1.0, 0.0, 0.0))
        value = q.get(name, fingers if "finger" in name else 0.0)
        if j["type"] in ("revolute", "continuous"):
            k = axis / np.linalg.norm(axis)
            K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            Rq = np.eye(3) + math.sin(value) * K + (1 - math.cos(value)) * K @ K
            T = T @ homogeneous((0, 0, 0), Rq)
        elif j["type"] == "prismatic":
            T = T @ homogeneous(axis * value, np.eye(3))
    return T


def run_fk(urdf, ref_json):
    joints = parse_joints(urdf)
    with open(ref_json) as f:
        ref = json.load(f)
    worst = 0.0
    links = None
    for cfg, data in ref.items():
        q = {k: float(v) for k, v in data["q"].items()}
        links = [k for k in data if k not in ("q", "fingers")]
        errs = []
        for link in links:
            T = fk(joints, q, link, float(data.get("fingers", 0.0)))
            e_p = float(np.abs(T[:3, 3] - np.asarray(data[link]["xyz"])).max())
            e_R = float(np.abs(T[:3, :3] - np.asarray(data[link]["R"])).max())
            errs.append(f"{link} pos {e_p:.2e} rot {e_R:.2e}")
            worst = max(worst, e_p, e_R)
        print(f"{cfg:26s} " + "; ".join(errs))
    print(f"max abs error over all configurations and links: {worst:.3e}")
    ok = worst <= 1e-9
    print("fk check:", "PASS" if ok else "FAIL", "(tolerance 1e-9)")
    return ok


def run_compare(urdf, ref_urdf):
    a, b = parse_joints(urdf), parse_joints(ref_urdf)
    diffs = []
    for name in sorted(set(a) | set(b)):
        if name not in a or name not in b:
            diffs.append(f"joint {name}: only in {'reference' if name in b else 'ours'}")
            continue
        ja, jb = a[name], b[name]
        for key in ("type", "parent", "child", "xyz", "rpy", "limit", "dynamics"):
            if ja[key] != jb[key]:
                diffs.append(f"joint {name} {key}: ours {ja[key]} reference {jb[key]}")
        if ja["type"] != "fixed" and (ja["axis"] or (1.0, 0, 0)) != (jb["axis"] or (1.0, 0, 0)):
            diffs.append(f"joint {name} axis: ours {ja['axis']} reference {jb['axis']}")
    ia, ib = parse_inertials(urdf), parse_inertials(ref_urdf)
    for name in sorted(set(ia) | set(ib)):
        if name not in ia or name not in ib:
            diffs.append(f"link {name}: only in {'reference' if name in ib else 'ours'}")
        elif ia[name] != ib[name]:
            diffs.append(f"link {name} inertial: ours {ia[name]} reference {ib[name]}")
    print(f"{len(a)} joints / {len(ia)} links in ours, {len(b)} / {len(ib)} in the reference")
    for d in diffs:
        print("DIFF", d)
    print(f"{len(diffs)} difference(s)")
    return not diffs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh_dir", nargs="?", help="fetch_description/meshes folder")
    ap.add_argument("--emit", action="store_true", help="print the XML of each link")
    ap.add_argument("--pad", type=float, default=1e-3, help="padding in metres (default 0.001)")
    ap.add_argument("--max-prims", type=int, default=8, help="most primitives per link (default 8)")
    ap.add_argument("--links", help="comma-separated links to derive (default: all)")
    ap.add_argument("--gain", type=float, default=SPLIT_GAIN,
                    help=f"least volume gain per extra slab (default {SPLIT_GAIN})")
    ap.add_argument("--write", metavar="URDF",
                    help="replace the <collision> elements (and their comment) of the derived links "
                         "in URDF, keeping everything else")
    ap.add_argument("--check", nargs=2, metavar=("URDF", "MESH_DIR"))
    ap.add_argument("--fk", nargs=2, metavar=("URDF", "FK_REFERENCE_JSON"))
    ap.add_argument("--compare", nargs=2, metavar=("URDF", "REFERENCE_URDF"))
    args = ap.parse_args(argv)
    if args.check or args.fk or args.compare:
        ok = True
        if args.check:
            ok &= run_check(*args.check)
        if args.fk:
            ok &= run_fk(*args.fk)
        if args.compare:
            ok &= run_compare(*args.compare)
        return 0 if ok else 1
    if not args.mesh_dir:
        ap.error("give MESH_DIR, or one of --check/--fk/--compare")
    links = args.links.split(",") if args.links else list(LINK_MESHES)
    derived = {}
    for link in links:
        prims = derive_link(link, args.mesh_dir, args.pad, args.max_prims, args.gain)
        hull_v = hull_of(link_triangles(link, args.mesh_dir).reshape(-1, 3)).volume
        total = sum(p.volume for p in prims)
        union = union_volume(prims, np.random.default_rng(1)) if len(prims) > 1 else total
        derived[link] = (prims, union / hull_v)
        print(f"<!-- {link}: {len(prims)} primitive(s), {total * 1e3:.4f} L, union {union * 1e3:.4f} L "
              f"(hull {hull_v * 1e3:.4f} L, union ratio {union / hull_v:.3f}) -->")
        for p in prims:
            print(f"<!--   {p.note}: {p.describe()} -->")
        if args.emit:
            print(link_geometry_xml(link, prims))
        sys.stdout.flush()
    if args.write:
        write_collisions(args.write, derived)
        print(f"wrote the <collision> elements of {len(derived)} link(s) into {args.write}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
