"""Geometry: exact analytic intersections, Embree meshes refined in float64, transforms, ray offsets."""

import analytic as an
import numpy as np
import pytest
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
    assert hits.offset.max() < 1e-8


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


def _box_grid(instanced, per_side=10, spacing=1.0, width=0.5, height=0.2):
    """per_side^2 boxes of ``width`` x ``width`` x ``height`` m on a grid of ``spacing`` m in z in [0, height],
    as translations of one mesh or as world-space copies; returns the scene and the boxes' (x, y) centres."""
    scene = et.Scene()
    box = et.TriangleMesh.box((width, width, height))
    centres = (np.stack(np.meshgrid(np.arange(per_side), np.arange(per_side), indexing="ij"), -1).reshape(-1, 2)
               - 0.5 * (per_side - 1)) * spacing
    for x, y in centres:
        if instanced:
            scene.add(box, et.absorber(), et.translate(x, y, 0.5 * height))
        else:
            scene.add(et.TriangleMesh(box.vertices + np.array([x, y, 0.5 * height]), box.triangles), et.absorber())
    return scene, centres


@pytest.mark.parametrize("instanced", [True, False])
def test_scene_wide_structure_finds_the_box_under_each_ray(instanced):
    """100 boxes (0.5 x 0.5 x 0.2 m, 1 m grid), one Embree scene of instances (or of 100 one-off meshes):
    a vertical ray from z = 3 at (x, y) hits box k's top face at t = 3 - 0.2 exactly where
    |x - x_k|, |y - y_k| < 0.25, and nothing elsewhere (the footprints are disjoint). Rays within 1e-6 m of
    a footprint's edge are left out (float32 may choose either side there). The expected box and t are
    computed here from the grid, not by the engine."""
    scene, centres = _box_grid(instanced)
    cs = scene.compile(et.Band(400, 500, 1))
    assert len(cs.aggregate().accelerator.frames) == 1  # one Embree frame holds every box
    rng = np.random.default_rng(7)
    xy = rng.uniform(-5.0, 5.0, (4000, 2))
    gap = np.abs(xy[:, None, :] - centres[None, :, :]) - 0.25  # (rays, boxes, 2)
    inside = (gap < 0).all(axis=2)
    keep = np.abs(gap).min(axis=(1, 2)) > 1e-6
    xy, inside = xy[keep], inside[keep]
    origins = np.column_stack([xy, np.full(len(xy), 3.0)]).T.copy()
    hits = cs.intersect(origins, np.tile([0.0, 0.0, -1.0], (len(xy), 1)).T.copy())
    expected = np.where(inside.any(axis=1), inside.argmax(axis=1), -1)
    assert 0.1 < (expected >= 0).mean() < 0.5
    np.testing.assert_array_equal(hits.prim, expected)
    hit = expected >= 0
    np.testing.assert_allclose(hits.t[hit], 2.8, rtol=0, atol=1e-14)
    assert np.all(np.isinf(hits.t[~hit]))
    np.testing.assert_allclose(hits.normal[:, hit].T, np.tile([0.0, 0.0, 1.0], (hit.sum(), 1)), atol=1e-15)


def test_rotated_and_scaled_instances_hit_in_float64():
    """A unit box placed by translate(0, 0, 2) @ rotate_z(a = 0.3) @ scale(2, 3, 0.5), with a second
    instance far away (a two-level structure). A ray from (0, 0, 10) down meets the top face, local
    z = 0.5 scaled to 0.25 above z = 2: t = 10 - 2.25 = 7.75, normal +z. The local face x = -0.5 scaled by
    2 is the world plane p . (cos a, sin a, 0) = -1 with outward normal (-cos a, -sin a, 0); the ray
    (-20 + t, 0, 2) meets it at t = 20 - 1 / cos a (inside the face: y_local = 0, |z| within it). The
    local face y = +0.5, scaled by 3, has its centre at (0, 0, 2) + 1.5 (-sin a, cos a, 0) and the outward
    normal M^-T (0, 1, 0) = R_z(a) (0, 1/3, 0) ~ (-sin a, cos a, 0) (a rotation's inverse transpose is
    itself); a ray from 10 m out along that normal, aimed back at the face centre, meets it at t = 10."""
    box = et.TriangleMesh.box((1.0, 1.0, 1.0))
    angle = 0.3
    transform = et.translate(0, 0, 2) @ et.rotate_z(angle) @ et.scale(2.0, 3.0, 0.5)
    scene = et.Scene()
    scene.add(box, et.absorber(), transform)
    scene.add(box, et.absorber(), et.translate(50, 0, 0))  # a second instance: a two-level structure
    cs = scene.compile(et.Band(400, 500, 1))
    hits = cs.intersect(np.array([[0.0, 0.0, 10.0], [-20.0, 0.0, 2.0]]).T, np.array([[0, 0, -1.0], [1.0, 0, 0]]).T)
    assert list(hits.prim) == [0, 0]
    assert hits.t[0] == pytest.approx(7.75, rel=1e-15)
    assert hits.t[1] == pytest.approx(20.0 - 1.0 / np.cos(angle), rel=1e-14)
    np.testing.assert_allclose(hits.normal[:, 1], [-np.cos(angle), -np.sin(angle), 0.0], atol=1e-15)
    side = np.array([-np.sin(angle), np.cos(angle), 0.0])
    centre = np.array([0.0, 0.0, 2.0]) + 1.5 * side
    hits = cs.intersect((centre + 10.0 * side)[:, None], -side[:, None])
    assert list(hits.prim) == [0] and hits.t[0] == pytest.approx(10.0, rel=1e-14)
    np.testing.assert_allclose(hits.normal[:, 0], side, atol=1e-15)


def test_tiny_distant_mesh_stays_on_the_float64_path():
    """A 10 m ground slab near the origin and a 0.1 mm box 1e4 m away in one scene: one float32 frame
    cannot hold both (its resolution near the box, ~5e-4 m, exceeds the box), so the box is left to its
    own float64-shifted frame (``exact``) and the slab is traced by Embree. Vertical rays at the box's top
    face (within 4e-5 m of its axis) all hit it, to float64 precision (plane distance ~1e-16 of 1e4 m);
    rays at the slab hit it at t = 1."""
    far = np.array([1e4, -1e4, 5e3])
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((10.0, 10.0, 1.0)), et.absorber(), et.translate(0, 0, -0.5))
    scene.add(et.TriangleMesh.box((1e-4, 1e-4, 1e-4)), et.absorber(), et.translate(*far))
    cs = scene.compile(et.Band(400, 500, 1))
    assert [list(f) for f in cs.aggregate().accelerator.frames] == [[0], [1]]  # a frame each
    rng = np.random.default_rng(2)
    targets = far + rng.uniform(-4e-5, 4e-5, (500, 3))
    targets[:, 2] = far[2] + 5e-5
    ground = np.column_stack([rng.uniform(-4, 4, (500, 2)), np.zeros(500)])
    origins = np.vstack([targets, ground]) + np.array([0.0, 0.0, 1.0])
    hits = cs.intersect(origins.T.copy(), np.tile([0.0, 0.0, -1.0], (1000, 1)).T.copy())
    np.testing.assert_array_equal(hits.prim, [1] * 500 + [0] * 500)
    assert np.abs(hits.point[2, :500] - (far[2] + 5e-5)).max() < 1e-11
    np.testing.assert_allclose(hits.t[500:], 1.0, rtol=0, atol=1e-15)


def test_rays_leaving_a_face_do_not_find_it_again():
    """Boxes 0.05 m wide spread over 10 m (a shared float32 frame ~7 m in radius, resolution ~4e-7 m, above
    the boxes' own spawn offsets of ~1e-8 m): rays leave random points of the boxes' side faces (found by
    tracing onto them, then offset by the engine's spawn offset along the normal) into the half-space the
    face looks at, at 70-89 deg elevation. They can hit no box: each box is convex, and such a ray rises
    >= tan(70 deg) x 0.05 m = 0.137 m over the 0.05 m gap to the next box, above its 0.1 m top. Any hit is
    the ray's own face re-found through float32 rounding (Embree reports it at t ~ 1e-7 m; the float64
    plane test puts it behind the origin)."""
    scene, centres = _box_grid(True, per_side=100, spacing=0.1, width=0.05, height=0.1)
    cs = scene.compile(et.Band(400, 500, 1))
    rng = np.random.default_rng(5)
    m = 4000
    k = rng.integers(0, len(centres), m)
    side = rng.integers(0, 4, m)  # +x, -x, +y, -y faces
    outward = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]])[side]
    along = np.array([[0, 1.0, 0], [0, 1.0, 0], [1.0, 0, 0], [1.0, 0, 0]])[side]
    points = np.column_stack([centres[k], rng.uniform(0.0, 0.1, m)]) + 0.025 * outward \
        + rng.uniform(-0.02, 0.02, (m, 1)) * along
    elevation = rng.uniform(np.radians(70), np.radians(89), m)
    directions = np.cos(elevation)[:, None] * outward + np.sin(elevation)[:, None] * np.array([0, 0, 1.0])
    start = cs.intersect((points + 0.01 * outward).T.copy(), -outward.T.copy())  # onto the face, as a bounce would
    assert np.all(start.prim == k)
    offset = start.offset
    origins = start.point + offset * start.normal
    hits = cs.intersect(origins, directions.T.copy())
    assert np.all(hits.prim == -1), f"{(hits.prim >= 0).sum()} rays re-found their own face"


def test_scene_wide_structure_pickles_and_traces_alike_on_threads():
    """A compiled box field pickled and unpickled (as a cluster worker receives meshes) rebuilds its
    Embree scenes and gives bit-identical hits; so does tracing the same rays from two threads at once."""
    import pickle
    from concurrent.futures import ThreadPoolExecutor

    scene, _ = _box_grid(True)
    cs = scene.compile(et.Band(400, 500, 1))
    rng = np.random.default_rng(3)
    origins = np.vstack([rng.uniform(-5, 5, (2, 20000)), np.full(20000, 3.0)])
    directions = _unit(np.column_stack([rng.normal(0, 0.3, (20000, 2)), -np.ones(20000)])).T.copy()
    reference = cs.intersect(origins, directions)
    assert (reference.prim >= 0).sum() > 2000
    clone = pickle.loads(pickle.dumps(scene)).compile(et.Band(400, 500, 1))
    accelerator = pickle.loads(pickle.dumps(cs.aggregate().accelerator))
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda c: c.intersect(origins, directions), [clone, cs]))
    results.append(accelerator.intersect(origins, directions, np.full(20000, np.inf)))
    for hits in results[:2]:
        np.testing.assert_array_equal(hits.prim, reference.prim)
        np.testing.assert_array_equal(hits.t, reference.t)
    np.testing.assert_array_equal(results[2][0], reference.t)
