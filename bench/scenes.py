"""Tool-neutral descriptions of the benchmark scenes: geometry as numpy arrays, spectra as tables.

Both tools are built from these same numbers (see ``etendue_side`` and ``raysect_side``). World frame:
metres, +Z up. Every observer sits where it says and looks where it says in the *world*; each tool's
builder turns that into its own convention (Étendue observers look along local -Z, Raysect's along
local +Z).
"""

from dataclasses import dataclass, field

import numpy as np

# The spectral band of every comparison: 15 bins over 375-740 nm (Raysect's default range).
BAND_MIN_NM, BAND_MAX_NM, BAND_BINS = 375.0, 740.0, 15
BAND_WIDTH_NM = BAND_MAX_NM - BAND_MIN_NM

# Planck's law, exact SI constants (only used to tabulate the Raysect blackbody).
_H, _C, _K = 6.62607015e-34, 299792458.0, 1.380649e-23


def planck_radiance_nm(wavelength_nm, temperature_K):
    """Blackbody spectral radiance in W/m^2/sr/nm."""
    lam = np.asarray(wavelength_nm, dtype=np.float64) * 1e-9
    return 2.0 * _H * _C**2 / lam**5 / np.expm1(_H * _C / (lam * _K * temperature_K)) * 1e-9


# ---------------------------------------------------------------------------------------------------
# (a) fibre in front of an emitting sphere


@dataclass(frozen=True)
class FibreScene:
    """Fibre face at the origin looking up +Z; emitting sphere centred on the axis at ``distance``."""

    fibre_radius: float = 1e-3
    acceptance_deg: float = 5.0
    sphere_radius: float = 0.1
    distance: float = 2.0
    radiance: float = 1.0  # W/m^2/sr/nm, flat

    def analytic_power(self):
        """P = pi R_s^2 L dlambda * 2 pi (1 - h / sqrt(h^2 + r^2)), exact while the sphere is inside the
        acceptance cone seen from every point of the fibre face."""
        h, r = self.distance, self.fibre_radius
        one_minus = r * r / (np.sqrt(h * h + r * r) * (np.sqrt(h * h + r * r) + h))  # 1 - h/sqrt(h^2+r^2)
        return np.pi * self.sphere_radius**2 * self.radiance * BAND_WIDTH_NM * 2.0 * np.pi * one_minus

    def sphere_half_angle_deg(self):
        """Largest angle from the fibre axis under which any face point sees the sphere."""
        return np.degrees(np.arcsin(self.sphere_radius / self.distance) + np.arctan(self.fibre_radius / self.distance))


# ---------------------------------------------------------------------------------------------------
# (b) pixel under an emitting disk made of triangles


def disk_mesh(radius, rings, segments, z, normal_down=True):
    """A ring triangulation of a disk of ``radius`` in the plane z = ``z``.

    A centre fan of ``segments`` triangles plus ``rings - 1`` rings of 2 ``segments`` quads-halves:
    ``segments * (2 rings - 1)`` triangles. Returns vertices (n, 3) float64 and triangles (m, 3) int;
    the right-hand-rule normal points to -Z when ``normal_down`` (towards an observer below).
    """
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    verts = [np.array([[0.0, 0.0, z]])]
    for k in range(1, rings + 1):
        rk = radius * k / rings
        verts.append(np.stack([rk * np.cos(angles), rk * np.sin(angles), np.full(segments, z)], axis=1))
    vertices = np.concatenate(verts)

    def idx(k, j):
        return np.where(k == 0, 0, 1 + (k - 1) * segments + j % segments)

    j = np.arange(segments)
    tris = [np.stack([np.zeros(segments, dtype=np.int64), idx(1, j), idx(1, j + 1)], axis=1)]
    for k in range(1, rings):
        a, b, c, d = idx(k, j), idx(k, j + 1), idx(k + 1, j), idx(k + 1, j + 1)
        tris.append(np.stack([a, c, d], axis=1))
        tris.append(np.stack([a, d, b], axis=1))
    triangles = np.concatenate(tris).astype(np.int64)
    if normal_down:
        triangles = triangles[:, ::-1].copy()
    return vertices, triangles


@dataclass(frozen=True)
class DiskScene:
    """1 cm square pixel at the origin looking up +Z; emitting disk mesh at height ``height``."""

    pixel_size: float = 0.01
    disk_radius: float = 0.5
    height: float = 0.5
    rings: int = 4
    segments: int = 48
    radiance: float = 1.0  # W/m^2/sr/nm, flat

    def mesh(self):
        return disk_mesh(self.disk_radius, self.rings, self.segments, self.height, normal_down=True)

    def irradiance_factor(self, points):
        """E / L at receiver ``points`` (p, 3) with normal +Z: Lambert's formula for a uniform Lambertian
        polygon, E = L/2 sum_edges angle_i (n . (v_i x v_{i+1}) / |v_i x v_{i+1}|), summed over the
        triangles of the mesh (exact for the inscribed polygon, not the round disk)."""
        vertices, triangles = self.mesh()
        rel = vertices[triangles][None] - np.asarray(points, dtype=float)[:, None, None, :]  # (p, m, 3, 3)
        a = rel / np.linalg.norm(rel, axis=-1, keepdims=True)
        b = np.roll(a, -1, axis=2)
        cross = np.cross(a, b)
        norm = np.linalg.norm(cross, axis=-1)
        angle = np.arctan2(norm, np.sum(a * b, axis=-1))
        per_triangle = np.sum(angle * cross[..., 2] / norm, axis=-1)  # (p, m)
        return np.abs(per_triangle).sum(axis=-1) / 2.0

    def analytic_power(self):
        """Small-pixel value for the inscribed polygon: the irradiance at the pixel centre x pixel area.

        The pixel's finite 1 cm size lowers it by 3.3e-5 relative (``finite_pixel_power``).
        """
        return self.radiance * float(self.irradiance_factor(np.zeros((1, 3)))[0]) * self.pixel_size**2 * BAND_WIDTH_NM

    def finite_pixel_power(self, order=4):
        """Exact power on the whole 1 cm pixel: the irradiance integrated over it (Gauss-Legendre,
        ``order`` x ``order`` points; converged to 1e-15 at order 4). This is also the exact total power
        of the (d) CCD, whose sensor is this pixel."""
        x, w = np.polynomial.legendre.leggauss(order)
        x, w = 0.5 * self.pixel_size * x, 0.5 * w
        X, Y = np.meshgrid(x, x)
        points = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
        mean_factor = float(np.sum(self.irradiance_factor(points) * np.outer(w, w).ravel()))
        return self.radiance * mean_factor * self.pixel_size**2 * BAND_WIDTH_NM


# ---------------------------------------------------------------------------------------------------
# (d) CCD array under the same emitting disk


@dataclass(frozen=True)
class CCDScene:
    """``pixels`` CCD whose sensor is the (b) pixel (same size, place and disk), ``spp`` samples per pixel.

    Pixels are ``disk.pixel_size / pixels[0]`` square; the summed image power equals the (b) pixel power.
    """

    pixels: tuple = (1024, 1024)
    spp: int = 16
    disk: DiskScene = field(default_factory=DiskScene)

    @property
    def width(self):
        return self.disk.pixel_size

    @property
    def height(self):
        return self.disk.pixel_size * self.pixels[1] / self.pixels[0]


# ---------------------------------------------------------------------------------------------------
# (c) camera: coloured Lambert spheres and boxes lit by a blackbody sphere


def box_mesh(lower, upper):
    """12 triangles of the box [lower, upper] with outward right-hand-rule normals."""
    (x0, y0, z0), (x1, y1, z1) = lower, upper
    vertices = np.array(
        [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
         [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], dtype=np.float64)
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    triangles = []
    for a, b, c, d in quads:
        triangles += [(a, b, c), (a, c, d)]
    return vertices, np.array(triangles, dtype=np.int64)


# Reflectance tables, 350-770 nm every 10 nm (beyond the band, so neither tool extrapolates).
TABLE_NM = np.arange(350.0, 771.0, 10.0)


def _sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


REFLECTANCES = {
    "grey": 0.15 + 0.45 * _sigmoid((TABLE_NM - 500.0) / 80.0),
    "red": 0.04 + 0.86 * _sigmoid((TABLE_NM - 595.0) / 15.0),
    "green": 0.05 + 0.65 * np.exp(-0.5 * ((TABLE_NM - 535.0) / 30.0) ** 2),
    "blue": 0.05 + 0.75 * _sigmoid(-(TABLE_NM - 490.0) / 18.0),
    "yellow": 0.06 + 0.84 * _sigmoid((TABLE_NM - 520.0) / 15.0),
}


@dataclass(frozen=True)
class Item:
    kind: str  # "sphere" or "box"
    colour: str
    centre: tuple = (0.0, 0.0, 0.0)
    radius: float = 0.0
    lower: tuple = (0.0, 0.0, 0.0)
    upper: tuple = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CameraScene:
    """256 x 256 pinhole camera; Lambert spheres and boxes on a floor box; one blackbody sphere."""

    pixels: tuple = (256, 256)
    fov_deg: float = 45.0
    position: tuple = (0.0, -4.2, 2.0)
    target: tuple = (0.0, 0.0, 0.45)
    up: tuple = (0.0, 0.0, 1.0)
    lamp_centre: tuple = (0.5, -0.6, 1.7)
    lamp_radius: float = 0.22
    lamp_temperature_K: float = 3200.0
    lamp_scale: float = 1e-3  # keeps values near 1 W/m^2/sr/nm (irrelevant to relative errors)
    items: tuple = field(default_factory=lambda: (
        Item("box", "grey", lower=(-2.5, -2.5, -0.1), upper=(2.5, 2.5, 0.0)),
        Item("sphere", "red", centre=(-0.65, 0.25, 0.4), radius=0.4),
        Item("sphere", "green", centre=(0.75, -0.15, 0.3), radius=0.3),
        Item("sphere", "blue", centre=(-0.1, -0.75, 0.2), radius=0.2),
        Item("box", "yellow", lower=(0.15, 0.45, 0.0), upper=(0.85, 1.15, 0.7)),
        Item("box", "blue", lower=(-1.55, -0.85, 0.0), upper=(-1.05, -0.35, 0.5)),
    ))

    def camera_frame(self):
        """(forward, up, right) world unit vectors of the camera."""
        forward = np.subtract(self.target, self.position).astype(float)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        return forward, up, right

    def lamp_table(self):
        """The blackbody tabulated finely (0.25 nm) over the band and a little beyond, for Raysect."""
        wl = np.arange(BAND_MIN_NM - 5.0, BAND_MAX_NM + 5.0 + 1e-9, 0.25)
        return wl, self.lamp_scale * planck_radiance_nm(wl, self.lamp_temperature_K)


def lit_rms_rel_error(mean, error, mask=None):
    """RMS over lit pixels (mean > 0, and ``mask``) of error / mean: the image relative error."""
    mean, error = np.asarray(mean, dtype=float), np.asarray(error, dtype=float)
    lit = mean > 0
    if mask is not None:
        lit &= mask
    if not lit.any():
        return float("inf")
    return float(np.sqrt(np.mean((error[lit] / mean[lit]) ** 2)))


# ---------------------------------------------------------------------------------------------------
# (e) a pixel over a field of boxes: cost against the number of objects


@dataclass(frozen=True)
class BoxField:
    """``count`` Lambert boxes on a square grid over a 10 m x 10 m patch of the z = 0 plane, lit by an
    emitting sphere high above, seen by a 1 cm cosine pixel 3 m up looking down (at the boxes, never
    at the lamp). Each box is half its grid spacing wide and 0.1 m tall; box k is the box
    ``box_mesh((0, 0, 0), size)`` translated to its corner, so the instanced and the flat scene are the
    same geometry. Flat spectrum (traced with one bin) over the common band."""

    count: int = 1
    extent: float = 10.0
    height: float = 0.1
    reflectance: float = 0.5
    pixel_size: float = 0.01
    pixel_height: float = 3.0
    lamp_centre: tuple = (1.0, 0.5, 8.0)
    lamp_radius: float = 0.5
    lamp_radiance: float = 1.0  # W/m^2/sr/nm, flat

    def placements(self):
        """(count, 3) lower corners and the (3,) size shared by every box."""
        per_side = int(np.ceil(np.sqrt(self.count)))
        spacing = self.extent / per_side
        i = np.arange(self.count)
        centres = (np.stack([i % per_side, i // per_side], axis=1) + 0.5) * spacing - 0.5 * self.extent
        size = np.array([0.5 * spacing, 0.5 * spacing, self.height])
        lower = np.column_stack([centres - 0.5 * size[:2], np.zeros(self.count)])
        return lower, size


# ---------------------------------------------------------------------------------------------------
# (f), (g) a closed grey room: many bounces


@dataclass(frozen=True)
class RoomScene:
    """A closed room, inside [-0.5, 0.5] x [-0.5, 0.5] x [0, 1] m, of six 2 cm Lambert walls
    (reflectance 0.5, flat), with a 0.5 m x 0.5 m emitting patch facing down 0.1 mm under the ceiling
    (flat 1 W/m^2/sr/nm, one-sided: its back faces the ceiling across the 0.1 mm gap).

    (f): a 1 cm cosine pixel 1 mm above the floor's centre looking up. (g): a 128 x 128 pinhole camera, 60 deg
    field of view, near one wall looking at the opposite one. A wall re-emits half of what reaches it:
    a path bounces rho / (1 - rho) = 1 time on average, and 0.5^10 ~ 1e-3 of paths survive 10 bounces.
    """

    half: float = 0.5
    height: float = 1.0
    wall: float = 0.02
    reflectance: float = 0.5
    patch: float = 0.5
    gap: float = 1e-4
    radiance: float = 1.0  # W/m^2/sr/nm
    pixel_size: float = 0.01
    pixel_height: float = 1e-3
    camera_pixels: tuple = (128, 128)
    camera_fov_deg: float = 60.0
    camera_position: tuple = (0.0, -0.45, 0.5)
    camera_target: tuple = (0.0, 0.5, 0.45)
    band_nm: tuple = (400.0, 700.0)

    def walls(self):
        """Six (lower, upper) boxes: floor, ceiling and four side walls, overlapping at the edges."""
        h, t, z = self.half, self.wall, self.height
        return [
            ((-h - t, -h - t, -t), (h + t, h + t, 0.0)),
            ((-h - t, -h - t, z), (h + t, h + t, z + t)),
            ((-h - t, -h - t, 0.0), (-h, h + t, z)),
            ((h, -h - t, 0.0), (h + t, h + t, z)),
            ((-h, -h - t, 0.0), (h, -h, z)),
            ((-h, h, 0.0), (h, h + t, z)),
        ]

    @property
    def patch_height(self):
        return self.height - self.gap

    def camera_frame(self):
        """(forward, up, right) world unit vectors of the camera (+Z up)."""
        forward = np.subtract(self.camera_target, self.camera_position).astype(float)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, (0.0, 0.0, 1.0))
        right /= np.linalg.norm(right)
        return forward, np.cross(right, forward), right


def two_seed_noise(a, b):
    """Relative noise of one image from two independent renders A, B of it: RMS of (A - B) / sqrt(2)
    over the mean of both (each image's own noise, whatever the renderer's error estimate says)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.sqrt(np.mean((a - b) ** 2 / 2.0)) / (0.5 * (a.mean() + b.mean())))
