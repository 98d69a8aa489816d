"""MJCF geoms as rerun primitives (capsules, boxes, spheres, cylinders, ellipsoids, meshes)."""

from __future__ import annotations

import mujoco
import numpy as np

from dadbench.viz.layout import unique_parts

#: MuJoCo's viewer shows geom groups 0-2 by default; higher groups are usually collision
#: geometry.
VISIBLE_GROUPS = 3


def xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternions in rerun's order (x, y, z, w).

    Parameters
    ----------
    q_wxyz : (..., 4) array
        Quaternions.

    Returns
    -------
    (..., 4) array
    """
    return np.asarray(q_wxyz)[..., [1, 2, 3, 0]]


def geom_archetype(model: mujoco.MjModel, g: int, color):
    """The rerun primitive for geom ``g`` in its own frame, or ``None`` if not drawable.

    Parameters
    ----------
    model : mujoco.MjModel
        The model.
    g : int
        Geom id.
    color : sequence of int
        RGBA, 0-255.

    Returns
    -------
    rerun archetype or None
    """
    import rerun as rr  # optional heavy dependency: loaded only to record

    t = int(model.geom_type[g])
    size = model.geom_size[g]
    G = mujoco.mjtGeom
    col = [tuple(int(c) for c in color)]
    if t == G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=col, fill_mode="solid")
    if t == G.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size[:3]], colors=col, fill_mode="solid")
    if t == G.mjGEOM_CAPSULE:
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                             translations=[[0, 0, -size[1]]], colors=col)
    if t == G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[[0, 0, 0]],
                              colors=col, fill_mode="solid")
    if t == G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size[:3]], colors=col, fill_mode="solid")
    if t == G.mjGEOM_PLANE:
        hx = size[0] if size[0] > 0 else 5.0
        hy = size[1] if size[1] > 0 else 5.0
        return rr.Boxes3D(half_sizes=[[hx, hy, 0.002]], centers=[[0, 0, -0.002]], colors=col,
                          fill_mode="solid")
    if t == G.mjGEOM_MESH:
        mid = int(model.geom_dataid[g])
        if mid < 0:
            return None
        va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        fa, fn = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
        return rr.Mesh3D(vertex_positions=model.mesh_vert[va:va + vn],
                         triangle_indices=model.mesh_face[fa:fa + fn], albedo_factor=col[0])
    return None  # hfield, sdf, ...: not drawn


def drawable_geoms(model: mujoco.MjModel, body: int) -> list[int]:
    """The geoms of ``body`` that are drawn: visible groups, not transparent, not hfield/sdf.

    Parameters
    ----------
    model : mujoco.MjModel
        The model.
    body : int
        Body id.

    Returns
    -------
    list of int
    """
    out = []
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) != body:
            continue
        if int(model.geom_group[g]) >= VISIBLE_GROUPS or model.geom_rgba[g][3] <= 0:
            continue
        if int(model.geom_type[g]) in (mujoco.mjtGeom.mjGEOM_HFIELD, mujoco.mjtGeom.mjGEOM_SDF):
            continue
        out.append(g)
    return out


def element_names(model: mujoco.MjModel, kind, n: int, prefix: str) -> list[str]:
    """Distinct entity-path parts for the ``n`` elements of ``kind`` (unnamed: prefix + id).

    Parameters
    ----------
    model : mujoco.MjModel
        The model.
    kind : mujoco.mjtObj
        The element type.
    n : int
        Elements.
    prefix : str
        Prefix of an unnamed element's part.

    Returns
    -------
    list of str
    """
    raw = [mujoco.mj_id2name(model, kind, i) or f"{prefix}{i}" for i in range(n)]
    return unique_parts(raw)
