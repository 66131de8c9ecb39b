"""Exact-geometry check of a posture: the avatar's limb capsules against the obstacles' convex parts.

The spheres approximate both sides; this measures what they leave. MuJoCo's ``mj_geomDistance`` gives the signed
distance between two convex geoms (capsule and convex mesh), whatever their contact bits.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

from harness.scene import Scene

__all__ = ["ExactCheck", "MeshCheck", "exact_penetration", "mesh_penetration"]


@dataclass(frozen=True)
class ExactCheck:
    """The deepest overlap [m] (0 when none) and the overlapping (capsule, convex part, depth) triples."""

    max_depth_m: float
    min_distance_m: float | None
    pairs: tuple[tuple[str, str, float], ...]


def _limb_capsules(m: mujoco.MjModel) -> list[int]:
    """The movable limb and trunk capsules; the pelvis is welded to the seat, and its overlap is no posture's doing."""
    return [
        g
        for g in range(m.ngeom)
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE and m.body_weldid[m.geom_bodyid[g]] != 0
    ]


def exact_penetration(scene: Scene, q: dict[str, float], *, within_m: float = 0.05) -> ExactCheck:
    """Signed distances between every avatar capsule and every convex part of the avoided objects at ``q``.

    Pairs farther apart than ``within_m`` [m] by their bounding spheres are skipped (their distance is larger).
    """
    m = scene.model
    d = scene.data_at(q)
    names = [m.geom(g).name for g in range(m.ngeom)]
    capsules = _limb_capsules(m)
    parts = [g for g, n in enumerate(names) if "_convex_" in n and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    if not parts or not capsules:
        return ExactCheck(0.0, None, ())
    cap, par = np.asarray(capsules), np.asarray(parts)
    # Bounding-sphere prune, vectorised; mj_geomDistance runs only on the pairs that can be within reach.
    centre_gap = np.linalg.norm(d.geom_xpos[cap][:, None] - d.geom_xpos[par][None], axis=2)
    near = centre_gap - m.geom_rbound[cap][:, None] - m.geom_rbound[par][None] < within_m
    overlapping, best = [], None
    for i, j in zip(*np.nonzero(near), strict=True):
        dist = mujoco.mj_geomDistance(m, d, int(cap[i]), int(par[j]), within_m, None)
        best = dist if best is None else min(best, dist)
        if dist < 0:
            overlapping.append((names[cap[i]], names[par[j]], float(-dist)))
    depth = max((p[2] for p in overlapping), default=0.0)
    return ExactCheck(float(depth), None if best is None else float(best), tuple(overlapping))


@dataclass(frozen=True)
class MeshCheck:
    """The deepest overlap [m] of a limb capsule with an object's own mesh (0 when none), and per capsule and
    object the overlaps, deepest first; contact of an end-effector with the surface at its target is left out."""

    max_depth_m: float
    pairs: tuple[tuple[str, str, float], ...]


def _capsule_samples(m: mujoco.MjModel, d: mujoco.MjData, g: int, spacing: float) -> np.ndarray:
    """Points along capsule ``g``'s axis, at most ``spacing`` [m] apart, ends included (world frame)."""
    half = float(m.geom_size[g, 1])
    axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
    n = max(2, int(np.ceil(2 * half / spacing)) + 1)
    return d.geom_xpos[g] + np.linspace(-half, half, n)[:, None] * axis


def mesh_penetration(
    scene: Scene, q: dict[str, float], *, target_tol_m: float = 2e-3, spacing_m: float = 2e-3
) -> MeshCheck:
    """How deep the avatar's limb capsules go into the avoided objects' own meshes at ``q`` (trimesh's signed
    distance to the mesh itself; no convex decomposition between).

    A capsule of radius r whose axis point lies s inside the surface (s < 0 outside) overlaps by r + s; the axis
    is sampled every ``spacing_m``, so a depth is low by at most half of that. The
    capsules ending at an end-effector site touch the surface there by design when the target is on it; for them,
    axis points within r + ``target_tol_m`` of a target are left out.
    """
    m = scene.model
    d = scene.data_at(q)
    capsules = _limb_capsules(m)
    targets = {}  # body id -> [(target point, site position)]
    for t in scene.targets:
        sid = m.site(t.site).id
        targets.setdefault(int(m.site_bodyid[sid]), []).append((np.asarray(t.point), d.site_xpos[sid].copy()))
    overlaps = []
    for obj in scene.objects:
        if not obj.avoid or obj.mesh is None:
            continue
        world = obj.world_mesh()
        lo, hi = world.bounds
        for g in capsules:
            r = float(m.geom_size[g, 0])
            pts = _capsule_samples(m, d, g, spacing_m)
            near_box = np.all((pts > lo - r) & (pts < hi + r), axis=1)
            for point, site in targets.get(int(m.geom_bodyid[g]), ()):
                off_axis = float(np.linalg.norm(pts - site, axis=1).min())
                near_box &= np.linalg.norm(pts - point, axis=1) > r + off_axis + target_tol_m
            if not near_box.any():
                continue
            depth = r + trimesh.proximity.signed_distance(world, pts[near_box])  # positive inside
            if depth.max() > 0:
                overlaps.append((m.geom(g).name, obj.name, float(depth.max())))
    overlaps.sort(key=lambda p: -p[2])
    return MeshCheck(overlaps[0][2] if overlaps else 0.0, tuple(overlaps))
