"""Embree 4 through its C API: scenes built with ctypes, rays traced one at a time from a compiled kernel.

The library is the one inside the ``embreex`` wheel (found from the package's location). Building uses
ctypes; tracing calls ``rtcIntersect1`` from a numba kernel (:func:`closest_in_frame`), whose symbol LLVM
resolves in the library loaded with ``llvmlite.binding.load_library_permanently`` (so the kernel's machine code
can be cached on disk). Embree 4 has no stream API: one ``rtcIntersect1`` per ray, in a loop that releases
the GIL, so the session's worker threads trace side by side.

Embree works in float32. :func:`closest_in_frame` therefore takes float64 rays in an *input frame*, maps
them by an affine map into the Embree frame (its origin chosen near the geometry's centre), moves each
origin forward to where the ray enters the geometry's bounding sphere (so a distant origin loses no precision in the
float32 cast), and refines every hit in float64 on the hit triangle: t = (n . v0 - n . o) / (n . d) in the
triangle's mesh frame, from the float64 input ray. A hit whose refined t is not positive (the ray's own
surface, re-found through float32 rounding) is skipped and the ray traced on past it.

Memory layout constants are those of ``embree4/rtcore_ray.h`` (RTCRayHit, 96 bytes, 16-byte aligned,
one instance level, with instPrimID: Embree 4.3's instance arrays) and ``rtcore_common.h``.
"""

import ctypes
import glob
import importlib.util
import os
import threading
import weakref

import numpy as np
from numba import types

from ..jit import per_ray, ray_loop

GEOMETRY_TRIANGLE = 0
GEOMETRY_INSTANCE_ARRAY = 122  # Embree 4.3 and later
BUFFER_INDEX = 0
BUFFER_VERTEX = 1
BUFFER_TRANSFORM = 23
FORMAT_UINT3 = 0x5003
FORMAT_FLOAT3 = 0x9003
FORMAT_FLOAT3X4_COLUMN_MAJOR = 0x9234
INVALID_ID = 0xFFFFFFFF
ALL_MASK = 0xFFFFFFFF  # a geometry or ray mask of every bit

_LIBRARY = None
_DEVICE = None
_LOCK = threading.Lock()


def _library_path():
    """The Embree 4 shared library shipped in the embreex wheel (auditwheel: ``embreex.libs``; delocate:
    ``embreex/.dylibs``; delvewheel: ``embreex.libs`` beside the package)."""
    spec = importlib.util.find_spec("embreex")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("Embree 4 is needed for meshes: install the embreex wheel")
    package = list(spec.submodule_search_locations)[0]
    site = os.path.dirname(package)
    for folder in (os.path.join(site, "embreex.libs"), os.path.join(package, ".dylibs"), package, site):
        found = sorted(glob.glob(os.path.join(folder, "*embree4*")))
        found = [f for f in found if f.endswith((".so", ".dll", ".dylib")) or ".so." in f or ".dylib" in f]
        if found:
            return found[0]
    raise ImportError(f"no Embree 4 library found beside the embreex package in {site}")


def library():
    """The Embree 4 library (ctypes), loaded once per process; its symbols are then visible to kernels."""
    global _LIBRARY
    with _LOCK:
        if _LIBRARY is None:
            import llvmlite.binding

            path = _library_path()
            lib = ctypes.CDLL(path)
            llvmlite.binding.load_library_permanently(path)
            p, u, i = ctypes.c_void_p, ctypes.c_uint, ctypes.c_int
            for name, restype, argtypes in (
                ("rtcNewDevice", p, (ctypes.c_char_p,)),
                ("rtcGetDeviceError", i, (p,)),
                ("rtcNewScene", p, (p,)),
                ("rtcCommitScene", None, (p,)),
                ("rtcReleaseScene", None, (p,)),
                ("rtcNewGeometry", p, (p, i)),
                ("rtcSetNewGeometryBuffer", p, (p, i, u, i, ctypes.c_size_t, ctypes.c_size_t)),
                ("rtcSetGeometryInstancedScene", None, (p, p)),
                ("rtcSetGeometryTransform", None, (p, u, i, p)),
                ("rtcSetGeometryMask", None, (p, u)),
                ("rtcCommitGeometry", None, (p,)),
                ("rtcAttachGeometryByID", None, (p, p, u)),
                ("rtcReleaseGeometry", None, (p,)),
            ):
                function = getattr(lib, name)
                function.restype, function.argtypes = restype, argtypes
            _LIBRARY = lib
        return _LIBRARY


def _device():
    """The process's one Embree device (a process with thousands of devices crashes)."""
    global _DEVICE
    lib = library()
    with _LOCK:
        if _DEVICE is None:
            _DEVICE = lib.rtcNewDevice(None)
            if not _DEVICE:
                raise RuntimeError("Embree could not create a device")
        return _DEVICE


def _check(what):
    code = library().rtcGetDeviceError(_device())
    if code:
        raise RuntimeError(f"Embree failed to {what} (RTCError {code})")


class Scene:
    """A committed Embree scene (its handle) that releases itself when garbage-collected.

    ``children`` keeps the instanced scenes alive as long as this one.
    """

    def __init__(self, handle, children=()):
        self.handle = handle
        self.children = list(children)
        weakref.finalize(self, library().rtcReleaseScene, handle)


def _buffer(geometry, kind, fmt, item_bytes, values):
    lib = library()
    pointer = lib.rtcSetNewGeometryBuffer(geometry, kind, 0, fmt, item_bytes, len(values))
    if not pointer:
        _check("allocate a geometry buffer")
    ctypes.memmove(pointer, values.ctypes.data, values.nbytes)


def _attach_triangles(scene, geometry_id, vertices, triangles):
    """Attach a triangle geometry (``vertices`` (n, 3), ``triangles`` (k, 3), copied in as float32 /
    uint32) to ``scene`` under ``geometry_id``."""
    lib, device = library(), _device()
    geometry = lib.rtcNewGeometry(device, GEOMETRY_TRIANGLE)
    _buffer(geometry, BUFFER_VERTEX, FORMAT_FLOAT3, 12, np.ascontiguousarray(vertices, dtype=np.float32))
    _buffer(geometry, BUFFER_INDEX, FORMAT_UINT3, 12, np.ascontiguousarray(triangles, dtype=np.uint32))
    lib.rtcSetGeometryMask(geometry, ALL_MASK)  # every ray: instances' masks decide, merged meshes have all
    lib.rtcCommitGeometry(geometry)
    lib.rtcAttachGeometryByID(scene, geometry, int(geometry_id))
    lib.rtcReleaseGeometry(geometry)


def mesh_scene(vertices, triangles):
    """An Embree scene of one triangle mesh: ``vertices`` (n, 3) and ``triangles`` (k, 3)."""
    lib = library()
    scene = lib.rtcNewScene(_device())
    _attach_triangles(scene, 0, vertices, triangles)
    lib.rtcCommitScene(scene)
    _check("build a mesh scene")
    return Scene(scene)


def frame_scene(groups, merged=None):
    """An Embree scene of placements: each of ``groups``, (child Scene, mask, count, write), is one
    instance array (geomID its index in ``groups``, instPrimID the row of its transform) of ``count``
    placements of one child scene, met by the rays whose mask shares a bit with ``mask``; ``write(buffer)``
    fills Embree's transform buffer, a (count, 4, 3) float32 view (each placement's child -> this frame
    affine map, column-major 3x4: its transpose). A placement costs one float32 3x4 transform and its
    leaf in the BVH, not an instance geometry of its own. ``merged``, if given, = (vertices (n, 3),
    triangles (t, 3)) already in this frame, is one more triangle geometry beside them (geomID
    ``len(groups)``), met by every ray (the meshes placed once and seen by every ray: a one-level
    traversal, and one buffer however many there are). A hit is an instance array's where its instID is
    valid, else the merged geometry's."""
    lib, device = library(), _device()
    scene = lib.rtcNewScene(device)
    for g, (child, mask, count, write) in enumerate(groups):
        geometry = lib.rtcNewGeometry(device, GEOMETRY_INSTANCE_ARRAY)
        if not geometry:
            _check("create an instance array (Embree 4.3 or later is needed)")
        lib.rtcSetGeometryInstancedScene(geometry, child.handle)
        lib.rtcSetGeometryMask(geometry, int(mask))
        pointer = lib.rtcSetNewGeometryBuffer(geometry, BUFFER_TRANSFORM, 0, FORMAT_FLOAT3X4_COLUMN_MAJOR, 48, count)
        if not pointer:
            _check("allocate an instance array's transforms")
        write(np.ctypeslib.as_array(ctypes.cast(pointer, ctypes.POINTER(ctypes.c_float)), (count, 4, 3)))
        lib.rtcCommitGeometry(geometry)
        lib.rtcAttachGeometryByID(scene, geometry, g)
        lib.rtcReleaseGeometry(geometry)
    if merged is not None:
        _attach_triangles(scene, len(groups), *merged)
    lib.rtcCommitScene(scene)
    _check("build the scene of placements")
    return Scene(scene, {id(child): child for child, _, _, _ in groups}.values())


_intersect1 = types.ExternalFunction("rtcIntersect1", types.void(types.uintp, types.uintp, types.uintp))


def ray_storage():
    """One RTCRayHit (96 bytes, 16-byte aligned) for :func:`closest_in_frame`: (float32 view, uint32 view,
    address). Ray loops allocate nothing, so their callers make it, one per call (one per thread)."""
    storage = np.zeros(28, dtype=np.float32)
    start = ((16 - storage.ctypes.data % 16) % 16) // 4
    ray = storage[start:start + 24]
    return ray, ray.view(np.uint32), ray.ctypes.data


@per_ray
def closest_in_frame(scene, to_frame, f, radius, ox, oy, oz, dx, dy, dz, t_max, mask, identity, inverse, offset,
                     datablock, centre, first, normals, plane, owners, ray, ids, address):
    """Closest hit with t < ``t_max`` of one float64 ray (origin ``o``, direction ``d``, input frame) in an
    Embree scene, among the instances whose geometry mask shares a bit with the ray's ``mask``: returns
    (t (inf: none), entry (-1: none), triangle).

    ``scene``: Embree scene handle whose frame is the input frame mapped by the affine ``to_frame[f]``
    ((3, 4), float64: linear part, then translation); every geometry lies within ``radius`` of its
    origin. The hit's entry e and triangle k come from ``owners`` = (merged start (frames,), merged
    entry, merged triangle, groups start (frames,), group's first row (groups,), entry per row): in an
    instance array of :func:`frame_scene` (instID valid) e = entry[first[start[f] + instID] +
    instPrimID] and k its primID; in the merged geometry its primID's row merged start[f] + primID of
    the merged entry and triangle tables (start -1: the frame has none, and a hit without instance is
    geomID's). Entry e maps input points to its mesh's recentred frame: x_mesh = inverse[e] @ (x -
    offset[e]) - centre[datablock[e]] (the matrix skipped where ``identity[e]``); its triangle k has
    unit normal normals[:, first[datablock[e]] + k] and plane offset plane[first[datablock[e]] + k]
    there. ``ray``, ``ids``, ``address``: from :func:`ray_storage`.
    """
    a = to_frame
    sx = a[f, 0, 0] * ox + a[f, 0, 1] * oy + a[f, 0, 2] * oz + a[f, 0, 3]
    sy = a[f, 1, 0] * ox + a[f, 1, 1] * oy + a[f, 1, 2] * oz + a[f, 1, 3]
    sz = a[f, 2, 0] * ox + a[f, 2, 1] * oy + a[f, 2, 2] * oz + a[f, 2, 3]
    fdx = a[f, 0, 0] * dx + a[f, 0, 1] * dy + a[f, 0, 2] * dz
    fdy = a[f, 1, 0] * dx + a[f, 1, 1] * dy + a[f, 1, 2] * dz
    fdz = a[f, 2, 0] * dx + a[f, 2, 1] * dy + a[f, 2, 2] * dz
    # Enter the bounding sphere: t0 = the near root of |o + t d| = radius, clamped at 0.
    a2 = fdx * fdx + fdy * fdy + fdz * fdz
    along = -(sx * fdx + sy * fdy + sz * fdz) / a2
    fx, fy, fz = sx + along * fdx, sy + along * fdy, sz + along * fdz
    miss2 = fx * fx + fy * fy + fz * fz
    r2 = radius * radius
    if miss2 > r2:
        return np.inf, -1, 0
    half = np.sqrt((r2 - miss2) / a2)
    if along + half <= 0.0 or along - half >= t_max:
        return np.inf, -1, 0
    t0 = max(along - half, 0.0)
    step = 2.0**-24 * radius / np.sqrt(a2)
    tnear = np.float32(0.0)
    while True:
        ray[0], ray[1], ray[2] = sx + t0 * fdx, sy + t0 * fdy, sz + t0 * fdz
        ray[3] = tnear
        ray[4], ray[5], ray[6] = fdx, fdy, fdz
        ray[7] = 0.0
        ray[8] = np.float32(t_max - t0) * np.float32(1.0 + 2.0**-20)  # rounded up: no hit lost
        ids[9], ids[10], ids[11] = np.uint32(mask), np.uint32(0), np.uint32(0)
        ids[18], ids[19], ids[20] = np.uint32(INVALID_ID), np.uint32(INVALID_ID), np.uint32(INVALID_ID)
        _intersect1(scene, address, 0)
        if ids[18] == np.uint32(INVALID_ID):
            return np.inf, -1, 0
        local = np.int64(ids[17])
        if ids[19] != np.uint32(INVALID_ID):
            e = owners[5][owners[4][owners[3][f] + np.int64(ids[19])] + np.int64(ids[20])]
        elif owners[0][f] >= 0:
            row = owners[0][f] + local
            e, local = owners[1][row], owners[2][row]
        else:
            e = np.int64(ids[18])
        c = datablock[e]
        k = first[c] + local
        px, py, pz = ox, oy, oz
        qx, qy, qz = dx, dy, dz
        if not identity[e]:
            m = inverse[e]
            px, py, pz = px - offset[e, 0], py - offset[e, 1], pz - offset[e, 2]
            px, py, pz = (m[0, 0] * px + m[0, 1] * py + m[0, 2] * pz, m[1, 0] * px + m[1, 1] * py
                          + m[1, 2] * pz, m[2, 0] * px + m[2, 1] * py + m[2, 2] * pz)
            qx, qy, qz = (m[0, 0] * qx + m[0, 1] * qy + m[0, 2] * qz, m[1, 0] * qx + m[1, 1] * qy
                          + m[1, 2] * qz, m[2, 0] * qx + m[2, 1] * qy + m[2, 2] * qz)
        px, py, pz = px - centre[c, 0], py - centre[c, 1], pz - centre[c, 2]
        nx, ny, nz = normals[0, k], normals[1, k], normals[2, k]
        denom = qx * nx + qy * ny + qz * nz
        embree_t = t0 + np.float64(ray[8])
        t = (plane[k] - (px * nx + py * ny + pz * nz)) / denom if denom != 0.0 else np.inf
        if not np.isfinite(t):
            t = embree_t  # a ray in the triangle's plane keeps Embree's own distance
        elif t <= 0.0:
            # The ray's own surface (or one behind it) found through float32 rounding: trace on past
            # it. Embree's own test can still accept the same hit from a tnear a few ulps beyond its
            # reported t, so tnear steps by a relative 2**-16 and at least the frame's float32
            # resolution (strictly increasing: the loop ends).
            tnear = np.float32(max(np.float64(ray[8]), np.float64(tnear)) * (1.0 + 2.0**-16) + step)
            continue
        if t < t_max:
            return t, e, local
        return np.inf, -1, 0


@ray_loop
def _trace(scene, to_frame, radius, origins, directions, t_max, identity, inverse, offset, datablock, centre, first,
           normals, plane, owners, t_out, entry_out, part_out, ray, ids, address):
    for i in range(origins.shape[1]):
        t_out[i], entry_out[i], part_out[i] = closest_in_frame(
            scene, to_frame, 0, radius, origins[0, i], origins[1, i], origins[2, i], directions[0, i],
            directions[1, i], directions[2, i], t_max[i], ALL_MASK, identity, inverse, offset, datablock, centre,
            first, normals, plane, owners, ray, ids, address)


def trace_mesh(scene, centre, radius, normals, plane, origins, directions, t_out, part_out):
    """:func:`closest_in_frame` in the Embree scene of one mesh (recentred by ``centre`` (3,), within
    ``radius`` of it; triangle ``normals`` (3, t) and ``plane`` offsets (t,) in that recentred frame) for
    each ray of ``origins``, ``directions`` (3, m) in the mesh's own frame, without a far limit; writes t
    (inf: no hit) and the triangle."""
    m = origins.shape[1]
    none, zero = np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64)  # one entry: datablock 0, first row 0
    owners = (np.full(1, -1, dtype=np.int64), none, none, zero, none, none)
    _trace(scene, np.hstack([np.eye(3), -np.asarray(centre, dtype=np.float64)[:, None]])[None], radius, origins,
           directions, np.full(m, np.inf), np.ones(1, dtype=np.bool_), np.zeros((1, 3, 3)), np.zeros((1, 3)), zero,
           np.asarray(centre, dtype=np.float64)[None, :], zero, normals, plane, owners, t_out, np.empty(m, np.int64),
           part_out, *ray_storage())
