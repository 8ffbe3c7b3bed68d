"""Placements are cheap: a Transform holds one matrix and derives the rest on demand, and the instances of
one mesh cost their rows in the scene-wide tables, not per-object copies (issue 10's memory target)."""

import pickle
import tracemalloc

import numpy as np
import pytest
from etendue import engine as et


def test_transform_derives_its_inverse_and_stretch_on_first_use():
    """T = translate(1, 2, 3) R_z(0.3) diag(2, 3, 4): closed forms M^-1 = diag(1/2, 1/3, 1/4) R_z(-0.3)
    (R_z orthogonal) and largest stretch 4 (the singular values of R diag(s) are s). The matrix is read-only
    (every derived value stays true), and a pickle (what a cluster worker receives) carries it alone."""
    t = et.translate(1, 2, 3) @ et.rotate_z(0.3) @ et.scale(2.0, 3.0, 4.0)
    assert t._inverse_linear is None and t._max_scale is None  # nothing derived before it is asked for
    c, s = np.cos(0.3), np.sin(0.3)
    inverse = np.diag([0.5, 1 / 3, 0.25]) @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(t.inverse_linear, inverse, rtol=0, atol=1e-15)
    np.testing.assert_allclose(t.normal_matrix, inverse.T, rtol=0, atol=1e-15)
    assert t.max_scale == pytest.approx(4.0, rel=1e-15)
    np.testing.assert_array_equal(t.offset, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="read-only"):
        t.matrix[0, 3] = 5.0
    clone = pickle.loads(pickle.dumps(t))
    assert clone._inverse_linear is None and not clone.is_identity and et.Transform().is_identity
    np.testing.assert_array_equal(clone.matrix, t.matrix)
    np.testing.assert_array_equal(clone.inverse_linear, t.inverse_linear)
    with pytest.raises(ValueError, match="read-only"):
        clone.offset[0] = 0.0


def _instanced_field(count):
    """One 12-triangle box placed ``count`` times on a 2 m grid (rotated about z by k mrad) and a lamp."""
    scene = et.Scene()
    box, grey = et.TriangleMesh.box((1.0, 1.0, 1.0)), et.lambertian(0.5)
    side = int(np.ceil(np.sqrt(count)))
    for k in range(count):
        scene.add(box, grey, et.translate(2.0 * (k % side), 2.0 * (k // side), 0.0)
                  @ et.rotate_z(1e-3 * k))
    scene.add(et.Sphere(0.5), et.emitter(1.0), et.translate(0, 0, 50))
    return scene


def test_instances_cost_their_rows_not_copies():
    """2,000 placements of one box, compiled and traced: the Python-side memory per placement (tracemalloc:
    numpy tables and objects, not Embree's own) stays under 1,000 B. What a placement must hold, counted:
    in the scene its 4x4 float64 matrix (128 B of data, ~110 B of array object), its Transform and Primitive
    objects and a list slot (~150 B); in the compiled tables the stacked rows the tracer reads (inverse
    linear part 72, offset 24, stretch, datablock, mask, instance-array row and per-primitive indices ~80 B)
    and the build's references to the matrices (8 B): ~745 B measured on CPython 3.13. Per-placement inverses, normal matrices and
    (mesh, transform) lists (the old layout: ~1.5 kB) do not fit. Each Transform's own inverse stays
    underived: the tables derive theirs stacked."""
    count = 2000
    origins, down = np.array([[0.0, 0.0, 5.0]]).T.repeat(4, axis=1), np.array([[0.0, 0.0, -1.0]]).T.repeat(4, axis=1)
    _instanced_field(10).compile(et.Band(400, 500, 1)).intersect(origins, down)  # one-off: kernels, caches
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        scene = _instanced_field(count)
        compiled = scene.compile(et.Band(400, 500, 1))
        hits = compiled.intersect(origins, down)
        per_placement = (tracemalloc.get_traced_memory()[0] - before) / count
    finally:
        tracemalloc.stop()
    np.testing.assert_allclose(hits.t, 4.5, rtol=0, atol=1e-14)  # the top face of the box at the origin
    assert np.all(hits.prim == 0)
    assert per_placement < 1000, f"{per_placement:.0f} B per placement"
    assert sum(map(len, compiled.aggregate().accelerator.frames)) == count
    assert all(p.transform._inverse_linear is None for p in scene.primitives[:count])


def _grid(stacked, per_side=6):
    """per_side^2 grey 0.5 x 0.5 x 0.2 m boxes on a 1 m grid (top faces at z = 0.2) and two emitting
    0.2 m boxes at z = 3 (light-sampling targets), placed as two stacks of matrices or one primitive per
    placement; returns the scene and the grey boxes' (x, y) centres."""
    scene = et.Scene()
    box, lamp = et.TriangleMesh.box((0.5, 0.5, 0.2)), et.TriangleMesh.box((0.2, 0.2, 0.2))
    grey, glow = et.lambertian(0.5), et.emitter(3.0, two_sided=True)
    centres = (np.stack(np.meshgrid(np.arange(per_side), np.arange(per_side), indexing="ij"), -1).reshape(-1, 2)
               - 0.5 * (per_side - 1))
    boxes = [et.translate(x, y, 0.1) for x, y in centres]
    lamps = [et.translate(-0.5, 0.0, 3.0), et.translate(0.5, 0.0, 3.0)]
    if stacked:
        scene.add_instances(box, grey, np.array([t.matrix for t in boxes]), name="boxes")
        scene.add_instances(lamp, glow, lamps, name="lamps")
    else:
        for t in boxes:
            scene.add(box, grey, t, name="boxes")
        for t in lamps:
            scene.add(lamp, glow, t, name="lamps")
    return scene, centres


def test_instances_trace_and_observe_as_their_placements_one_by_one():
    """A stack of placements is the same scene as one primitive per placement: vertical rays from z = 2
    (below the lamps) hit grey box k's top face at t = 2 - 0.2 where |x - x_k|, |y - y_k| < 0.25 (computed here from the
    grid; rays within 1e-6 m of a footprint's edge left out), the same primitive, t and normal bit for
    bit either way, and after a pickle round trip (what a cluster worker receives). A fixed-seed pixel
    reading under the two emitting instances (light-sampling targets) is bit-identical too."""
    (stacked, centres), (single, _) = _grid(True), _grid(False)
    band = et.Band(400, 500, 1)
    rng = np.random.default_rng(5)
    xy = rng.uniform(-3.5, 3.5, (3000, 2))
    gap = np.abs(xy[:, None, :] - centres[None, :, :]) - 0.25
    inside, keep = (gap < 0).all(axis=2), np.abs(gap).min(axis=(1, 2)) > 1e-6
    xy, inside = xy[keep], inside[keep]
    origins = np.column_stack([xy, np.full(len(xy), 2.0)]).T.copy()
    down = np.tile([0.0, 0.0, -1.0], (len(xy), 1)).T.copy()
    expected = np.where(inside.any(axis=1), inside.argmax(axis=1), -1)
    reference = single.compile(band).intersect(origins, down)
    np.testing.assert_array_equal(reference.prim, expected)
    np.testing.assert_allclose(reference.t[expected >= 0], 1.8, rtol=0, atol=1e-14)
    for scene in (stacked, pickle.loads(pickle.dumps(stacked))):
        hits = scene.compile(band).intersect(origins, down)
        for name in ("prim", "t", "part", "normal"):
            np.testing.assert_array_equal(getattr(hits, name), getattr(reference, name))
    pixel = et.Pixel(0.05, 0.05, sampling="cosine", transform=et.translate(0.0, 0.0, 0.2001))
    a, b = (et.observe(s, pixel, 4000, band=band, seed=9) for s in (stacked, single))
    assert a.power_W > 0 and a.rel_error < 0.2
    assert (a.power_W, a.power_error_W) == (b.power_W, b.power_error_W)


def test_bad_instances_are_refused_and_leave_the_scene_as_it_was():
    """A singular, non-affine or malformed placement, or a shape that is not a mesh, is an error naming
    the setting (and the first bad placement); the scene keeps what it held."""
    scene, _ = _grid(True, per_side=2)
    box = et.TriangleMesh.box((1.0, 1.0, 1.0))
    stack = np.tile(np.eye(4), (4, 1, 1))
    stack[2, 1, 1] = 0.0
    with pytest.raises(ValueError, match=r"transforms\[2\] is singular"):
        scene.add_instances(box, et.lambertian(0.5), stack)
    stack[2, 1, 1], stack[3, 3, 0] = 1.0, 0.5
    with pytest.raises(ValueError, match=r"transforms\[3\] must be affine"):
        scene.add_instances(box, et.lambertian(0.5), stack)
    with pytest.raises(ValueError, match=r"transforms must be a \(k, 4, 4\) stack"):
        scene.add_instances(box, et.lambertian(0.5), np.eye(4))
    with pytest.raises(ValueError, match="instances place a TriangleMesh"):
        scene.add_instances(et.Sphere(1.0), et.lambertian(0.5), np.eye(4)[None])
    assert [len(group) for group in scene.instances] == [4, 2] and scene.primitives == []
    stack[3, 3, 0] = 0.0
    placed = scene.add_instances(box, et.lambertian(0.5), stack)
    stack[0, 0, 3] = 7.0  # the caller's array is copied: changing it later moves nothing
    assert placed.matrices[0, 0, 3] == 0.0 and not placed.matrices.flags.writeable


def test_a_stack_of_instances_costs_its_matrix_and_table_rows():
    """2,000 placements as one stack, compiled and traced: under 400 B each on the Python side (the
    4x4 float64 matrix, 128 B, and the ~190 B of table rows counted in
    test_instances_cost_their_rows_not_copies; no Primitive or Transform objects, no copy of the
    stack): 316 B measured on CPython 3.13."""
    count = 2000
    box, grey = et.TriangleMesh.box((1.0, 1.0, 1.0)), et.lambertian(0.5)
    matrices = np.tile(np.eye(4), (count, 1, 1))
    matrices[:, 0, 3], matrices[:, 1, 3] = 2.0 * (np.arange(count) % 45), 2.0 * (np.arange(count) // 45)
    origins, down = np.array([[0.0, 0.0, 5.0]]).T.repeat(4, axis=1), np.array([[0.0, 0.0, -1.0]]).T.repeat(4, axis=1)
    et.Scene().add_instances(box, grey, matrices[:10])  # one-off imports outside the count
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        scene = et.Scene()
        scene.add_instances(box, grey, matrices)
        compiled = scene.compile(et.Band(400, 500, 1))
        hits = compiled.intersect(origins, down)
        per_placement = (tracemalloc.get_traced_memory()[0] - before) / count
    finally:
        tracemalloc.stop()
    np.testing.assert_allclose(hits.t, 4.5, rtol=0, atol=1e-14)
    assert np.all(hits.prim == 0) and sum(map(len, compiled.aggregate().accelerator.frames)) == count
    assert per_placement < 400, f"{per_placement:.0f} B per placement"


def test_meshes_placed_once_share_one_merged_geometry_and_trace_the_same():
    """Meshes placed once, seen by every kind of ray, are one merged Embree geometry per frame (their
    triangles' placements in a table); a mesh placed twice stays instanced, and so does one whose
    visibility word lacks a ray kind (a merged geometry has one mask). Hits are the same either way:
    a ray straight down onto each box's top face (z = 1, closed form) finds that box's primitive."""
    from etendue.engine.geometry.aggregate import Aggregate
    from etendue.engine.geometry.visibility import EVERY, RayKind, primitive_word

    boxes = [et.TriangleMesh.box((1.0, 1.0, 1.0)) for _ in range(3)]
    shared = et.TriangleMesh.box((1.0, 1.0, 1.0))
    shapes = boxes + [shared, shared]
    placements = [(i, mesh, et.translate(2.0 * i, 0.0, 0.5)) for i, mesh in enumerate(shapes)]
    words = np.full(len(shapes), EVERY, dtype=np.int64)
    words[2] = primitive_word(RayKind.ALL & ~RayKind.GLOSSY, False)
    accelerator = Aggregate(placements, len(shapes), (), words).accelerator
    accelerator.tables()
    start, entry, part, groups, group_first, rows = accelerator._owners
    assert start.tolist() == [0]
    assert sorted(set(entry.tolist())) == [0, 1]  # box 2 (not every ray sees it) and the shared mesh: instanced
    assert len(entry) == 24 and sorted(part[entry == 0].tolist()) == list(range(12))
    # Instanced: one instance array for box 2, one for the shared mesh's two placements.
    assert groups.tolist() == [0] and group_first.tolist() == [0, 1] and rows.tolist() == [2, 3, 4]
    origins = np.array([[2.0 * i for i in range(len(shapes))], np.zeros(len(shapes)), np.full(len(shapes), 5.0)])
    directions = np.tile([[0.0], [0.0], [-1.0]], (1, len(shapes)))
    t, prim, _, point, normal, _ = Aggregate(placements, len(shapes), (), words).intersect(
        origins, directions, np.full(len(shapes), np.inf))
    assert prim.tolist() == list(range(len(shapes)))
    np.testing.assert_allclose(t, 4.0, rtol=1e-12)
    np.testing.assert_allclose(normal, directions * -1.0, atol=1e-12)


def test_instance_arrays_group_placements_by_mesh_and_word_and_name_each_hit():
    """Placements of two meshes, their stacks interleaved on the grid, with two visibility words (every
    third placement of mesh A hidden from glossy rays): one Embree instance array per (mesh, word) in
    the frame, and each hit names its own placement. Rays straight down from z = 5 onto placement k at
    (2k, 0) hit its top face, z = 1 (A: unit box) or z = 0.5 + 0.25 (B: half-height box) (closed form),
    as primitive k's number; glossy rays pass through the hidden A placements to the floor (a large
    rectangle at z = 0, t = 5)."""
    from etendue.engine.geometry.aggregate import Aggregate
    from etendue.engine.geometry.visibility import (
        EVERY,
        GLOSSY,
        RayKind,
        primitive_word,
    )

    a, b = et.TriangleMesh.box((1.0, 1.0, 1.0)), et.TriangleMesh.box((1.0, 1.0, 0.5))
    count = 30
    on_a = np.arange(count) % 2 == 0
    order = np.r_[np.flatnonzero(on_a), np.flatnonzero(~on_a)]  # primitive numbers: A's stack, then B's
    x = 2.0 * order
    stacks = []
    for chosen in (on_a[order], ~on_a[order]):
        stack = np.tile(np.eye(4), (int(chosen.sum()), 1, 1))
        stack[:, 0, 3], stack[:, 2, 3] = x[chosen], 0.5
        stacks.append(stack)
    floor = (0, et.Rectangle(200.0, 200.0), et.translate(30.0, 0.0, 0.0))
    words = np.full(count + 1, EVERY, dtype=np.int64)
    hidden = 1 + np.flatnonzero(on_a[order] & (order % 3 == 0))  # A placements hidden from glossy rays
    words[hidden] = primitive_word(RayKind.ALL & ~RayKind.GLOSSY, False)
    aggregate = Aggregate([floor], count + 1, [(a, stacks[0]), (b, stacks[1])], words)
    aggregate.tables()
    _, _, _, groups, group_first, rows = aggregate.accelerator._owners
    assert groups.tolist() == [0] and len(group_first) == 3  # (A, every ray), (A, no glossy), (B, every ray)
    assert sorted(rows.tolist()) == list(range(count))
    origins = np.array([2.0 * np.arange(count), np.zeros(count), np.full(count, 5.0)])
    down = np.tile([[0.0], [0.0], [-1.0]], (1, count))
    top = np.where(on_a, 1.0, 0.75)
    prim_of = np.empty(count, dtype=np.int64)
    prim_of[order] = 1 + np.arange(count)
    t, prim, _, _, normal, _ = aggregate.intersect(origins, down, np.full(count, np.inf))
    np.testing.assert_array_equal(prim, prim_of)
    np.testing.assert_allclose(t, 5.0 - top, rtol=1e-12)
    np.testing.assert_allclose(normal, -down, atol=1e-12)
    t, prim, _, _, _, _ = aggregate.intersect(origins, down, np.full(count, np.inf), GLOSSY)
    seen = ~np.isin(prim_of, hidden)
    np.testing.assert_array_equal(prim[seen], prim_of[seen])
    assert np.all(prim[~seen] == 0) and seen.sum() == count - len(hidden) and len(hidden) == 5
    np.testing.assert_allclose(t[~seen], 5.0, rtol=1e-12)
