"""tgrasp: task-oriented grasp data from a Rust core.

Meshes come back in SI units (metres, kilograms) in the object's own frame.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numpy as np

from . import _native

__version__: str = _native.__version__

__all__ = [
    "Mesh",
    "Pregrasps",
    "__version__",
    "builtin_names",
    "builtin_object",
    "load_mesh",
    "map_pregrasps",
    "sample_surface",
    "stream_points",
]


@dataclass(frozen=True)
class Mesh:
    """A repaired triangle mesh with its report and mass properties.

    Attributes:
        vertices: (V, 3) float64, metres, object frame.
        triangles: (F, 3) uint32 vertex indices, counter-clockwise seen from outside.
        summary: the report of `tg-gen mesh --json` (volume_m3, mass_kg,
            center_of_mass, inertia_kg_m2 about the centre of mass, max_radius_m,
            mass_method, warnings, ...).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    summary: dict[str, Any] = field(repr=False)

    @property
    def center_of_mass(self) -> np.ndarray:
        """(3,) centre of mass in metres."""
        return np.asarray(self.summary["center_of_mass"], dtype=np.float64)

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) inertia tensor about the centre of mass, kg m^2."""
        return np.asarray(self.summary["inertia_kg_m2"], dtype=np.float64)


def _mesh(parts: tuple[np.ndarray, np.ndarray, str]) -> Mesh:
    vertices, triangles, summary = parts
    return Mesh(vertices=vertices, triangles=triangles, summary=json.loads(summary))


def load_mesh(
    path: str | PathLike[str],
    *,
    scale: float | None = None,
    size_m: float | None = None,
    density: float = 1000.0,
) -> Mesh:
    """Load an OFF/OBJ/STL/PLY file, repair it and scale it to metres.

    Args:
        path: the mesh file; the format comes from the extension.
        scale: multiply file coordinates by this to get metres.
        size_m: or scale so that the longest bounding-box side is this many metres.
        density: of the homogeneous solid, kg/m^3.

    Raises:
        ValueError: the file is unreadable or invalid (the message names the
            file and the line or byte offset).
    """
    return _mesh(_native.load_mesh(str(path), scale, size_m, density))


def builtin_names() -> list[str]:
    """Names of the built-in procedural objects, in catalogue order."""
    return list(_native.builtin_names())


def builtin_object(name: str, *, density: float = 1000.0) -> Mesh:
    """Build one built-in object (metres). Raises KeyError for an unknown name."""
    return _mesh(_native.builtin_object(name, density))


def sample_surface(mesh: Mesh, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map points of the unit square to the surface, uniformly by area (thesis eq. 6.19).

    Args:
        mesh: the mesh to sample.
        u: (N, 2) float64 points of [0, 1]^2 (values outside are clamped).

    Returns:
        points (N, 3) metres, triangle indices (N,) uint32, unit outward normals (N, 3).
    """
    u = np.ascontiguousarray(u, dtype=np.float64)
    return _native.sample_surface(mesh.vertices, mesh.triangles, u)


@dataclass(frozen=True)
class Pregrasps:
    """Palm poses in the object frame, +z of the palm the approach direction.

    Attributes:
        position: (N, 3) palm-face centre, metres.
        quaternion: (N, 4) orientation as (w, x, y, z).
        spread: (N,) the hand's pregrasp DoF in [0, 1].
        target: (N, 3) the aimed surface point (unbiased) or offset point (minimal), metres.
    """

    position: np.ndarray
    quaternion: np.ndarray
    spread: np.ndarray
    target: np.ndarray


def map_pregrasps(
    mesh: Mesh,
    x: np.ndarray,
    *,
    param: str = "unbiased",
    tau_g: float = 0.1,
    standoff_m: float | None = None,
) -> Pregrasps:
    """Map points of [0, 1]^6 to pregrasps (thesis 5.3.1.2, 6.4.1).

    Args:
        mesh: the object.
        x: (N, 6) float64. unbiased: (dof, s0, s1, q0, q1, q2); minimal: (ox, oy, roll, pitch, yaw, dof).
        param: "unbiased" or "minimal".
        tau_g: cosine bound of the approach cone about the inward normal (unbiased).
        standoff_m: distance the palm starts back from the target along the approach.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    com = [float(c) for c in mesh.summary["center_of_mass"]]
    out = _native.map_pregrasps(
        mesh.vertices, mesh.triangles, com, float(mesh.summary["max_radius_m"]), x, param, tau_g, standoff_m
    )
    return Pregrasps(*out)


def stream_points(run_seed: int, object_name: str, indices: np.ndarray, k: int) -> np.ndarray:
    """(N, k) float64 points of [0, 1)^k of the counter-based stream of (run_seed, object, index).

    The same (seed, object, index) always gives the same row, whoever computes it.
    """
    indices = np.ascontiguousarray(indices, dtype=np.uint64)
    return _native.stream_points(run_seed, object_name, indices, k)
