"""The tgrasp bindings against independent computations (numpy, trimesh)."""

from __future__ import annotations

import numpy as np
import pytest
import tgrasp


def test_builtins_load_with_consistent_arrays() -> None:
    names = tgrasp.builtin_names()
    assert len(names) >= 12
    mesh = tgrasp.builtin_object(names[0])
    assert mesh.vertices.shape[1] == 3 and mesh.vertices.dtype == np.float64
    assert mesh.triangles.shape[1] == 3 and mesh.triangles.dtype == np.uint32
    assert mesh.triangles.max() < len(mesh.vertices)
    assert mesh.summary["watertight"]
    # Volume from the returned arrays by the divergence theorem.
    a, b, c = (mesh.vertices[mesh.triangles[:, k]] for k in range(3))
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    assert volume == pytest.approx(mesh.summary["volume_m3"], rel=1e-9)


def test_unknown_builtin_is_a_key_error() -> None:
    with pytest.raises(KeyError):
        tgrasp.builtin_object("no-such-object")


def test_bad_file_error_names_file_and_line(tmp_path) -> None:
    bad = tmp_path / "bad.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n")
    with pytest.raises(ValueError, match=r"bad\.off.*line 4"):
        tgrasp.load_mesh(bad)


def test_size_m_scales_longest_side(tmp_path) -> None:
    path = tmp_path / "tet.off"
    path.write_text("OFF\n4 4 0\n0 0 0\n2 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")
    mesh = tgrasp.load_mesh(path, size_m=0.5)
    extent = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    assert extent.max() == pytest.approx(0.5)
    assert mesh.summary["volume_m3"] == pytest.approx((0.5 * 0.25 * 0.25) / 6.0 * 8 / 8, rel=1e-12)


def quat_rotate_z(q: np.ndarray) -> np.ndarray:
    """Image of +z under (w, x, y, z) unit quaternions, written out independently."""
    w, x, y, z = q.T
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)


def test_surface_samples_lie_on_their_triangles_and_follow_area() -> None:
    from scipy import stats

    mesh = tgrasp.builtin_object(tgrasp.builtin_names()[0])
    u = tgrasp.stream_points(7, "surface-test", np.arange(40_000), 2)
    points, tris, normals = tgrasp.sample_surface(mesh, u)
    a, b, c = (mesh.vertices[mesh.triangles[tris, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    area2 = np.linalg.norm(n, axis=1)
    # On the plane of the triangle, inside it (barycentric sub-areas add up).
    assert np.allclose(np.einsum("ij,ij->i", points - a, n / area2[:, None]), 0, atol=1e-12)
    sub = sum(np.linalg.norm(np.cross(q - points, r - points), axis=1) for q, r in ((a, b), (b, c), (c, a)))
    assert np.allclose(sub, area2, rtol=1e-9)
    assert np.allclose(normals, n / area2[:, None], atol=1e-12)
    # Hits per triangle follow the areas (chi-square on groups of triangles).
    all_n = np.cross(
        mesh.vertices[mesh.triangles[:, 1]] - mesh.vertices[mesh.triangles[:, 0]],
        mesh.vertices[mesh.triangles[:, 2]] - mesh.vertices[mesh.triangles[:, 0]],
    )
    areas = np.linalg.norm(all_n, axis=1) / 2
    groups = np.arange(len(areas)) * 20 // len(areas)
    expected = np.bincount(groups, weights=areas) / areas.sum() * len(tris)
    observed = np.bincount(groups[tris], minlength=20)
    assert stats.chisquare(observed, expected).pvalue > 1e-4


def test_unbiased_pregrasps_respect_the_cone_and_minimal_back_off() -> None:
    mesh = tgrasp.builtin_object(tgrasp.builtin_names()[0])
    x = tgrasp.stream_points(3, "pregrasp-test", np.arange(5_000), 6)
    g = tgrasp.map_pregrasps(mesh, x, param="unbiased", tau_g=0.1)
    assert np.allclose(np.linalg.norm(g.quaternion, axis=1), 1)
    approach = quat_rotate_z(g.quaternion)
    # The target's triangle: the nearest surface sample is the target itself, so use
    # the sampler again with the same (s0, s1) to get its outward normal.
    _, _, normals = tgrasp.sample_surface(mesh, x[:, 1:3])
    assert np.all(np.einsum("ij,ij->i", approach, -normals) >= 0.1 - 1e-12)
    # The palm starts behind the target along the approach.
    back = g.target - g.position
    assert np.allclose(np.cross(back, approach), 0, atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", back, approach) > 0)
    m = tgrasp.map_pregrasps(mesh, x, param="minimal")
    back = m.target - m.position
    assert np.all(np.einsum("ij,ij->i", back, quat_rotate_z(m.quaternion)) > 0)


def test_stream_is_deterministic_and_keyed() -> None:
    a = tgrasp.stream_points(1, "obj", np.array([5, 6, 7]), 4)
    b = tgrasp.stream_points(1, "obj", np.array([7, 5]), 4)
    assert np.array_equal(a[2], b[0]) and np.array_equal(a[0], b[1])
    c = tgrasp.stream_points(2, "obj", np.array([5]), 4)
    assert not np.array_equal(a[0], c[0])
    assert np.all((a >= 0) & (a < 1))
