"""Mass properties against trimesh, an independent implementation.

For every closed mesh in ../shared/meshes and every built-in object, volume,
centre of mass and inertia about the centre of mass must agree with trimesh to
1e-6, relative to the size of the quantity (the volume; the max radius for the
centre of mass; the largest inertia entry for the tensor). Open or overlapping
soups have no exact answer: there we check that the robust method gives a
physical one (positive volume within the convex hull, centre of mass inside the
bounding box, positive-definite inertia) and says so in a warning.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import tgrasp
import trimesh
from conftest import shared_meshes

REL = 1e-6
DENSITY = 1000.0


def mesh_files() -> list[Path]:
    root = shared_meshes()
    if root is None:
        return []
    return sorted(p for p in root.rglob("*") if p.suffix.lower() in {".off", ".obj", ".stl", ".ply"})


def reference(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    ref = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    ref.density = DENSITY
    return ref


def load_reference(path: Path) -> trimesh.Trimesh:
    ref = trimesh.load(path, force="mesh", process=True, skip_materials=True)
    # Texture seams split vertices; the geometry is what counts.
    ref.merge_vertices(merge_tex=True, merge_norm=True)
    ref.density = DENSITY
    return ref


def assert_same_mass(ours: tgrasp.Mesh, ref: trimesh.Trimesh, name: str) -> None:
    s = ours.summary
    assert s["mass_method"] == "exact", name
    volume = ref.volume
    if volume < 0:
        ref.invert()
        volume = ref.volume
    assert abs(s["volume_m3"] - volume) <= REL * abs(volume), (name, s["volume_m3"], volume)
    com_err = np.linalg.norm(ours.center_of_mass - ref.center_mass)
    assert com_err <= REL * s["max_radius_m"], (name, ours.center_of_mass, ref.center_mass)
    inertia_ref = ref.moment_inertia
    scale = np.abs(inertia_ref).max()
    assert np.abs(ours.inertia - inertia_ref).max() <= REL * scale, (name, ours.inertia, inertia_ref)


@pytest.mark.parametrize("name", tgrasp.builtin_names())
def test_builtin_objects_match_trimesh(name: str) -> None:
    ours = tgrasp.builtin_object(name, density=DENSITY)
    ref = reference(ours.vertices, ours.triangles)
    assert ref.is_watertight and ref.is_winding_consistent, name
    assert ref.volume > 0, f"{name} is not wound outward"
    assert_same_mass(ours, ref, name)


@pytest.mark.parametrize("path", mesh_files(), ids=lambda p: p.parent.name + "/" + p.name)
def test_shared_meshes_match_trimesh_or_are_physical(path: Path, meshes_dir: Path) -> None:
    ours = tgrasp.load_mesh(path, density=DENSITY)
    s = ours.summary
    ref = load_reference(path)
    closed_both = ref.is_watertight and ref.is_winding_consistent and s["watertight"]
    if closed_both and s["mass_method"] == "exact":
        assert_same_mass(ours, ref, str(path))
        return
    if closed_both:
        # Closed shells that cross each other: trimesh sums them (double counting
        # the overlap); the solid is their union, between the largest shell and the sum.
        shells = ref.split(only_watertight=False)
        largest = max(abs(p.volume) for p in shells)
        total = sum(abs(p.volume) for p in shells)
        assert 0.97 * largest <= s["volume_m3"] <= 1.01 * total, (path, largest, s["volume_m3"], total)
    # No exact answer exists: the robust method must be physical and say so.
    assert s["mass_method"] != "exact" or s["watertight"], path
    if s["mass_method"] != "exact":
        assert any("voxel" in w for w in s["warnings"]), s["warnings"]
    hull = ref.convex_hull.volume
    assert 0 < s["volume_m3"] <= hull * 1.02, (path, s["volume_m3"], hull)
    lo, hi = np.asarray(s["bbox_min"]), np.asarray(s["bbox_max"])
    assert np.all(ours.center_of_mass >= lo) and np.all(ours.center_of_mass <= hi)
    assert np.all(np.linalg.eigvalsh(ours.inertia) > 0)


def test_shared_meshes_are_found(meshes_dir: Path) -> None:
    files = mesh_files()
    assert len(files) >= 20, f"expected the PSB and scanned meshes under {meshes_dir}"
