"""Geometry: exact analytic intersections, Embree meshes refined in float64, transforms, ray offsets."""

import numpy as np
import pytest

import analytic as an
from etendue import engine as et
from etendue.engine.geometry.mesh import DegenerateMeshError


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_sphere_hit_distance_far_and_grazing():
    """A ray from distance D along the axis of a sphere of radius R hits at t = D - R exactly.

    From 1e4 m away at a 1e-3 m sphere the naive quadratic loses ~all digits (b^2 ~ c); the geometric
    discriminant keeps the relative error near 1e-16 of t. A grazing ray at impact parameter
    b = R (1 - 1e-12) still hits, at t = sqrt(D^2 - b^2)-ish (checked against the stable closed form).
    """
    sphere = et.Sphere(1e-3)
    d_far = 1e4
    t, _ = sphere.intersect(np.array([[0.0, 0.0, d_far]]).T, np.array([[0.0, 0.0, -1.0]]).T)
    assert abs(t[0] - (d_far - 1e-3)) <= 4e-16 * d_far
    b = 1e-3 * (1 - 1e-12)
    t, _ = sphere.intersect(np.array([[b, 0.0, 1.0]]).T, np.array([[0.0, 0.0, -1.0]]).T)
    expected = 1.0 - np.sqrt((1e-3 - b) * (1e-3 + b))
    assert np.isfinite(t[0]) and abs(t[0] - expected) < 1e-15
    t, _ = sphere.intersect(np.array([[1e-3 * (1 + 1e-9), 0.0, 1.0]]).T, np.array([[0.0, 0.0, -1.0]]).T)
    assert np.isinf(t[0])


def test_sphere_from_inside_and_behind():
    """From the centre the hit is at t = R; a sphere behind the ray is never hit (t > 0 only)."""
    sphere = et.Sphere(2.0)
    t, _ = sphere.intersect(np.zeros((3, 1)), np.array([[0.0, 0.6, 0.8]]).T)
    assert t[0] == pytest.approx(2.0, rel=1e-15)
    t, _ = sphere.intersect(np.array([[0.0, 0.0, 5.0]]).T, np.array([[0.0, 0.0, 1.0]]).T)
    assert np.isinf(t[0])


def test_planar_shapes_and_transforms():
    """A scaled, rotated, translated disk: the world hit point, t and unit normal follow the transform.

    Disk of local radius 1 scaled by 2 (world radius 2) at z = 3, tilted 90 deg about X so its normal is
    -Y: a ray along +Y from (1.9, -5, 3) hits at (1.9, 0, 3), t = 5; at x = 2.1 it misses.
    """
    scene = et.Scene()
    scene.add(et.Disk(1.0), et.absorber(), et.translate(0, 0, 3) @ et.rotate_x(np.pi / 2) @ et.scale(2.0))
    cs = scene.compile(et.Band(400, 500, 1))
    hits = cs.intersect(np.array([[1.9, -5.0, 3.0], [2.1, -5.0, 3.0]]).T, np.array([[0.0, 1.0, 0.0]] * 2).T)
    assert hits.prim.tolist() == [0, -1]
    assert hits.t[0] == pytest.approx(5.0, rel=1e-14)
    np.testing.assert_allclose(hits.point[:, 0], [1.9, 0.0, 3.0], atol=1e-14)
    np.testing.assert_allclose(hits.normal[:, 0], [0.0, -1.0, 0.0], atol=1e-15)
    rect = et.Rectangle(2.0, 1.0)
    t, _ = rect.intersect(np.array([[0.99, 0.49, 1.0], [1.01, 0.0, 1.0]]).T, np.array([[0.0, 0.0, -1.0]] * 2).T)
    assert t[0] == pytest.approx(1.0) and np.isinf(t[1])


def test_mesh_hits_refined_in_float64_far_from_origin():
    """A 1 mm box 1e4 m from the origin: hits land on the face plane to float64 precision.

    The vertices are recentred before the float32 cast, and t is recomputed from the plane in
    float64, so the hit point's distance from the face plane is ~1e-16 of 1e4 m, not float32's 1e-3 m.
    """
    mesh = et.TriangleMesh.box((1e-3, 1e-3, 1e-3))
    offset = np.array([1e4, -1e4, 5e3])
    scene = et.Scene()
    scene.add(mesh, et.absorber(), et.translate(*offset))
    cs = scene.compile(et.Band(400, 500, 1))
    rng = np.random.default_rng(1)
    targets = offset + rng.uniform(-4e-4, 4e-4, (1000, 3))
    targets[:, 2] = offset[2] + 5e-4
    origins = targets + np.array([0.0, 0.0, 1.0])
    hits = cs.intersect(origins.T.copy(), np.tile([0.0, 0.0, -1.0], (1000, 1)).T.copy())
    assert np.all(hits.prim == 0)
    assert np.abs(hits.point[2] - (offset[2] + 5e-4)).max() < 1e-11
    np.testing.assert_allclose(hits.normal.T, np.tile([0.0, 0.0, 1.0], (1000, 1)), atol=1e-12)
    # The spawn offset scales with the mesh, not with the distance from the world origin.
    assert cs.spawn_offset(hits, np.arange(1000)).max() < 1e-8


def test_closed_mesh_does_not_leak():
    """A pixel inside a closed absorbing box, with an emitter outside, reads exactly 0.

    Every path leaves the pixel and must hit a wall; a leak through shared edges or self-intersection
    after offsetting would let light in. 2e5 samples, cosine sampling.
    """
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((1.0, 1.0, 1.0)), et.absorber())
    scene.add(et.Sphere(5.0), et.emitter(1.0, two_sided=True))
    pixel = et.Pixel(0.1, 0.1, transform=et.rotate_x(0.3))
    reading = et.observe(scene, pixel, 200_000, band=et.Band(400, 500, 1))
    assert reading.power_W == 0.0


def test_reflections_inside_mesh_sphere_do_not_self_intersect():
    """Inside a closed tessellated sphere that emits L and reflects with rho = 1: no ray escapes.

    With the emitter excluded from light sampling (``target=False``) every vertex adds exactly L with
    weight 1, so a path cut at max_depth 5 carries exactly 5 L and the estimate has zero variance:
    radiance over a 100 nm band = 500 to a relative 1e-12, and every path is truncated. A ray leaking
    through a shared edge, or re-hitting its own triangle after the offset, would change the count.
    """
    mesh = et.TriangleMesh(*an.uv_sphere(1.0))
    scene = et.Scene()
    scene.add(mesh, et.emitter(1.0, two_sided=True, bsdf=et.Lambertian(1.0)), target=False)
    pixel = et.Pixel(0.01, 0.01, transform=et.rotate_x(0.7))
    reading = et.observe(scene, pixel, 20_000, band=et.Band(400, 500, 1), max_depth=5)
    assert reading.radiance_W_m2_sr / 100.0 == pytest.approx(5.0, rel=1e-12)
    assert reading.radiance_error_W_m2_sr < 1e-12 * 500
    assert reading.truncated_paths == 20_000


def test_degenerate_meshes_are_refused():
    """Meshes with no usable triangle, NaN vertices or out-of-range indices raise a clear error."""
    with pytest.raises(DegenerateMeshError, match="non-zero area"):
        et.TriangleMesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]])
    with pytest.raises(DegenerateMeshError, match="NaN"):
        et.TriangleMesh([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(DegenerateMeshError, match="indices"):
        et.TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]])
    mesh = et.TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], [[0, 1, 2], [0, 1, 3]])
    assert mesh.degenerate_triangles == 1 and len(mesh.triangles) == 1


def test_transform_validation_and_inverse():
    """Transforms compose right-to-left, invert exactly and refuse singular or non-affine matrices."""
    t = et.translate(1, 2, 3) @ et.rotate_z(0.3) @ et.scale(2.0, 3.0, 4.0)
    p = np.array([[0.1, -0.2, 0.3]]).T
    np.testing.assert_allclose(t.to_local_point(t.point(p)), p, atol=1e-15)
    np.testing.assert_allclose(t.inverse().point(t.point(p)), p, atol=1e-15)
    with pytest.raises(ValueError, match="singular"):
        et.scale(1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="affine"):
        et.Transform(np.ones((4, 4)))


def test_thousands_of_meshes_share_one_embree_device():
    """4,000 separate meshes (a Blender scene of that many objects): each mesh's Embree scene used to
    make an Embree device of its own, and the process crashed beyond ~3,000. A sight line through the
    field of small triangles, far from all of them, sees the emitting sphere behind: L exactly (no
    triangle is in its way)."""
    scene = et.Scene()
    rng = np.random.default_rng(4)
    for corner in rng.uniform(-20.0, 20.0, (4000, 3)) + np.array([0.0, 0.0, 30.0]):
        if np.hypot(corner[0], corner[1]) < 1.0:
            continue  # keep the line of sight clear
        scene.add(et.TriangleMesh(corner + np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]), [[0, 1, 2]]),
                  et.absorber())
    scene.add(et.Sphere(1.0), et.emitter(2.0), et.translate(0, 0, 100))
    reading = et.observe(scene, et.SightLine(et.rotate_x(np.pi)), 4, band=et.Band(500, 510, 1))
    assert reading.radiance_W_m2_sr == pytest.approx(2.0 * 10.0, rel=1e-12)
