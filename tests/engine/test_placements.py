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
    objects and a list slot (~150 B); in the compiled tables the stacked rows the tracer reads (linear part
    72, inverse 72, offset, mesh centre and placed centre 3 x 24, triangle start, scales, ids, per-primitive
    indices ~80 B): ~730 B measured on CPython 3.11 and 3.13. Per-placement inverses, normal matrices and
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
    assert len(compiled._meshes.traced) == count
    assert all(p.transform._inverse_linear is None for p in scene.primitives[:count])
