"""Observers: where rays start, with which weights, and how much étendue they collect.

Every observer looks along its local -Z axis (as Blender cameras and lights do) and turns a batch of
sample indices into rays and estimator weights. For an aperture of area A that accepts directions
within ``acceptance`` of its axis, the power is

    P = int_A int_acc L(x, w) cos(theta) dw dA  (W per nm of the spectral radiance's band),

estimated from N samples as P ~ (1/N) sum W_j L_j with W_j = A cos(theta_j) / p(w_j):

* uniform hemisphere  W = 2 pi A cos(theta)        (pdf 1 / 2 pi)
* cosine hemisphere   W = pi A                     (pdf cos / pi)
* uniform cone        W = Omega A cos(theta)       (pdf 1 / Omega, Omega = 2 pi (1 - cos theta_max))
* targeted            W = A cos(theta) / (c p_light + (1 - c) p_own): a one-sample MIS mixture of
  the light sampler (:mod:`.lights`) and the observer's own distribution (balance heuristic), with
  c the probability of sampling the lights: 0.9 for emitters whose bounding cones are small, less as
  those cones approach a hemisphere, 0 where no targeted emitter is within reach.

The étendue is G = pi A sin^2(theta_max) (pi A for a hemisphere), and the mean radiance is P / G, so an
aperture filled with uniform radiance L reads L (Raysect instead divides by 2 pi A or Omega A; see
README). Delta lights (points, spots, delta suns) cannot be hit by sampled directions: apertures add
their irradiance on the sampled aperture point, A E_delta, to each sample.
Cameras and sight lines have no area (G = 0): their weight is 1 and they estimate radiance only.
"""

import math

import numpy as np

from .. import arguments
from ..jit import per_ray, ray_loop
from ..lights.sampler import draw_at, pdf_at, select_at
from ..sampling import warps as samplers
from ..sampling.scalar import concentric_disk, cosine_hemisphere, uniform_cone
from .base import Observer, RayBatch, pixel_counts, rigid_frame

TARGETED_PROBABILITY = 0.9


class ApertureObserver(Observer):
    """A planar aperture of ``pixels`` cells in the local z = 0 plane accepting light from -Z."""

    def __init__(self, transform, sampling_name, own, targeted, aperture, targets):
        self.transform = rigid_frame(transform)
        if targets is not None and not targeted:
            raise ValueError("targets apply only to sampling='targeted'")
        self.targets = None if targets is None else tuple(targets)
        self.sampling_name = sampling_name
        self._own = own
        self._targeted = targeted
        self.axis = -self.transform.axis_z
        # What the ray kernel (:func:`_own_rays`) draws from: the aperture (a disk of radius r: extent
        # (r, r); a rectangle: (width, height)), the cells' layout (:meth:`_cell_layout`), the own
        # distribution (cosine, or a uniform cone of sin^2(half-angle / 2)) and the frame (3 x 4, by rows).
        self._disk = isinstance(aperture, samplers.DiskSampler)
        self._extent = (aperture.radius,) * 2 if self._disk else (aperture.width, aperture.height)
        self._cells = self._cell_layout()
        self._cosine = isinstance(own, samplers.CosineHemisphere)
        self._sin2_half = 0.0 if self._cosine else float(own.sin2_half)
        self._frame = tuple(self.transform.matrix[:3].ravel().tolist())

    def _cell_layout(self):
        """(nx, cell width, cell height, x of cell 0's left edge, y of row 0's top edge) in the local
        plane (m): cell (col, row) of a pixel index p = row nx + col is centred at (x0 + (col + 1/2) w,
        y0 - (row + 1/2) h). One cell at the origin here; detectors of many override it."""
        return 1, 0.0, 0.0, 0.0, 0.0

    @property
    def dimensions(self):
        """Uniforms per sample: aperture 2 + direction 2 (+ strategy choice 1 + light 3 if targeted)."""
        return 8 if self._targeted else 4

    def generate(self, rng, pixel, lights, uniforms=None):
        """Rays for samples of ``pixel`` (k,): a :class:`RayBatch` of power weights W (m^2 sr) whose area
        points are the ray origins (see :meth:`Observer.generate`)."""
        k = len(pixel)
        u = rng.random((self.dimensions, k)) if uniforms is None else np.ascontiguousarray(uniforms, dtype=np.float64)
        pixel = np.ascontiguousarray(pixel, dtype=np.int64)
        points, directions = np.empty((3, k)), np.empty((3, k))
        own = (self._disk, *self._extent, *self._cells, self._cosine, self._sin2_half, self._frame)
        if not self._targeted:
            cos = np.empty(k)
            _own_rays(u, pixel, *own, points, directions, cos)
            return RayBatch(points, directions, self._own_weight(cos), points)
        weights = np.empty(k)
        cones, planes, deltas = lights.n_cones, len(lights.planes), lights.n_deltas
        scratch = (np.zeros((lights.n_smooth, 1)), np.empty((cones, 3, 1)), np.empty((cones, 1)),
                   np.zeros((planes, 1)), np.empty((deltas, 3, 1)), np.empty((deltas, 1)), np.empty((deltas, 1)))
        _targeted_rays(u, pixel, *own, self.area, np.cos(self.acceptance), np.sin(self.acceptance),
                       float(samplers.cone_solid_angle(np.sin(0.5 * self.acceptance) ** 2)), lights.tables,
                       lights.n_smooth, points, directions, weights, *scratch)
        return RayBatch(points, directions, weights, points)

    def with_sampling(self, sampling):
        """The same observer (geometry, placement, targets) with another sampling strategy."""
        return self._with(sampling)

    def _own_weight(self, cos):
        """W = A cos / p_own in closed form: cosine pi A, uniform hemisphere 2 pi A cos, cone Omega A cos."""
        if self._cosine:
            return np.full(len(cos), np.pi * self.area)
        return (self._own.solid_angle * self.area) * cos


@per_ray
def _own_ray(u, i, pixel, disk, extent_x, extent_y, nx, cell_w, cell_h, x0, y0, cosine, sin2_half, frame):
    """Sample ``i`` of an aperture's own distribution, from uniforms ``u[0:4, i]``: a point uniform on the
    aperture (``u[0:2]``; a disk of radius ``extent_x`` by the concentric map, or an ``extent_x`` x
    ``extent_y`` rectangle) in the cell of ``pixel`` (see :meth:`ApertureObserver._cell_layout`), and a
    direction (``u[2:4]``) cosine-distributed or uniform in the cone of ``sin2_half`` about local -Z, the
    observer's view axis. Returns the world point (m) and unit direction through the rigid ``frame`` (the
    rows of its 3 x 4 matrix, 12 numbers: a tuple, which the compiler keeps in registers, where an array's
    entries would be re-read after every store and the loop not vectorised), and the direction's cosine
    to the axis."""
    if disk:
        x, y = concentric_disk(u[0, i], u[1, i])
        x, y = extent_x * x, extent_y * y
    else:
        x, y = (u[0, i] - 0.5) * extent_x, (u[1, i] - 0.5) * extent_y
    row = pixel // nx if nx > 1 else 0  # one integer division, none for a single cell
    col = pixel - row * nx
    x += x0 + (col + 0.5) * cell_w
    y += y0 - (row + 0.5) * cell_h
    if cosine:
        lx, ly, lz = cosine_hemisphere(u[2, i], u[3, i])
    else:
        lx, ly, lz = uniform_cone(u[2, i], u[3, i], sin2_half)
    cos = lz
    lz = -lz  # the observer looks along its local -Z
    px = frame[0] * x + frame[1] * y + frame[3]
    py = frame[4] * x + frame[5] * y + frame[7]
    pz = frame[8] * x + frame[9] * y + frame[11]
    wx = frame[0] * lx + frame[1] * ly + frame[2] * lz
    wy = frame[4] * lx + frame[5] * ly + frame[6] * lz
    wz = frame[8] * lx + frame[9] * ly + frame[10] * lz
    return px, py, pz, wx, wy, wz, cos


@ray_loop
def _own_rays(u, pixel, disk, extent_x, extent_y, nx, cell_w, cell_h, x0, y0, cosine, sin2_half, frame, points,
              directions, cos):
    """Rays of :func:`_own_ray`, one per column of ``u`` (>= 4, k): world ``points`` and ``directions``
    (3, k) and the cosines ``cos`` (k,) to the axis."""
    for i in range(u.shape[1]):
        points[0, i], points[1, i], points[2, i], directions[0, i], directions[1, i], directions[2, i], cos[i] = \
            _own_ray(u, i, pixel[i], disk, extent_x, extent_y, nx, cell_w, cell_h, x0, y0, cosine, sin2_half, frame)


@ray_loop
def _targeted_rays(u, pixel, disk, extent_x, extent_y, nx, cell_w, cell_h, x0, y0, cosine, sin2_half, frame,
                   area, cos_acc, sin_acc, acceptance, lights, n_smooth, points, directions, weights, prob,
                   cone_axes, sin2, plane_omega, delta_w, delta_r, delta_f):
    """Targeted rays, one per column of ``u`` (8, k): the point and own direction of :func:`_own_ray`, the
    lights' selection at the point for the acceptance cone (``cos_acc``, ``sin_acc``; ``acceptance`` its solid
    angle, sr) and a light
    direction (``u[5:8]``; :func:`~etendue.engine.lights.sampler.draw_at`), one of the two by ``u[4]``
    against the mixture probability c (:func:`_light_probability`), and the weight A cos / (c p_light +
    (1 - c) p_own) (m^2 sr; 0 outside the acceptance). Writes ``points``, ``directions`` (3, k) and
    ``weights`` (k,); the selection arrays are one column of scratch space."""
    ax, ay, az = -frame[2], -frame[6], -frame[10]  # the view axis, local -Z
    own_density = 1.0 / math.pi if cosine else 1.0 / (4.0 * math.pi * sin2_half)
    for i in range(u.shape[1]):
        px, py, pz, wx, wy, wz, _ = _own_ray(u, i, pixel[i], disk, extent_x, extent_y, nx, cell_w, cell_h, x0, y0,
                                             cosine, sin2_half, frame)
        select_at(lights, 0, px, py, pz, ax, ay, az, cos_acc, sin_acc, False, prob, cone_axes, sin2, plane_omega,
                  delta_w, delta_r, delta_f)
        valid, _, _, lx, ly, lz, _ = draw_at(lights, n_smooth, 0, u[5, i], u[6, i], u[7, i], px, py, pz, prob,
                                             cone_axes, sin2, delta_w, delta_r)
        c = _light_probability(prob, sin2, plane_omega, acceptance) if valid else 0.0
        if u[4, i] < c:
            wx, wy, wz = lx, ly, lz
        cos = wx * ax + wy * ay + wz * az
        # The own density of the chosen direction: within the cone |w - axis|^2 / 4 <= sin^2(half / 2)
        # (no cancellation for narrow cones), or cos / pi.
        if cosine:
            own_pdf = max(cos, 0.0) * own_density
        else:
            dx, dy, dz = wx - ax, wy - ay, wz - az
            own_pdf = own_density if 0.25 * (dx * dx + dy * dy + dz * dz) <= sin2_half else 0.0
        pdf = c * pdf_at(lights, 0, px, py, pz, wx, wy, wz, prob, cone_axes, sin2) + (1.0 - c) * own_pdf
        points[0, i], points[1, i], points[2, i] = px, py, pz
        directions[0, i], directions[1, i], directions[2, i] = wx, wy, wz
        weights[i] = area * cos / pdf if pdf > 0.0 and own_pdf > 0.0 else 0.0


@per_ray
def _light_probability(prob, sin2, plane_omega, acceptance):
    """The probability c of sampling the lights in the targeted mixture, at the point whose selection is
    column 0 of ``prob``, ``sin2`` and ``plane_omega``, for an acceptance cone of solid angle ``acceptance`` (sr).

    TARGETED_PROBABILITY when the selected emitters' bounding cones are small, falling as
    (Omega_light / 2 pi)^2 as they approach a hemisphere (a bounding sphere seen from close by is
    mostly empty of emitter for a flat or irregular source, and there the observer's own
    distribution is the better one), and in proportion Omega_acceptance / Omega_light when the
    light cones are wider than the acceptance (most light samples would fall outside it; 0 below
    1 %: the few light samples that would land inside the acceptance are then too rare to show in the
    sample variance, a heavy tail, not a bias). Omega_light = sum_k s_k Omega_k over the candidates
    (cones exactly, flat emitters by their estimate). Any c in [0, 1) keeps the mixture unbiased: the
    pdf uses the same c.
    """
    n_cones = sin2.shape[0]
    omega = 0.0
    for k in range(n_cones):
        omega += prob[k, 0] * 4.0 * math.pi * sin2[k, 0]
    for j in range(plane_omega.shape[0]):
        omega += prob[n_cones + j, 0] * plane_omega[j, 0]
    fill = min(omega / (2.0 * math.pi), 1.0)
    useful = min(1.0, acceptance / max(omega, 1e-300))
    return TARGETED_PROBABILITY * (1.0 - fill * fill) * (useful if useful >= 0.01 else 0.0)


class CCDArray(ApertureObserver):
    """A ``width`` x ``height`` (m) detector of ``pixels`` = (nx, ny) square-packed pixels.

    ``sampling``: "cosine" (default), "uniform" hemisphere or "targeted" (``targets``: names of the
    emitting primitives to aim at; default every light-sampling target of the scene). Power images are (ny, nx) with
    row 0 at the top (+Y) and column 0 at the left (-X) as seen looking along -Z.
    """

    kind = "ccd"
    imaging = True
    strategies = ("uniform", "cosine", "targeted")
    _STRATEGIES = {"uniform": samplers.UniformHemisphere, "cosine": samplers.CosineHemisphere}

    def __init__(self, pixels, width, height, sampling="cosine", transform=None, targets=None):
        self.pixels = pixel_counts(pixels)
        self.width = arguments.positive("width", width)
        self.height = arguments.positive("height", height)
        if sampling not in ("uniform", "cosine", "targeted"):
            raise ValueError(f"sampling must be 'uniform', 'cosine' or 'targeted', got {sampling!r}")
        own = self._STRATEGIES.get(sampling, samplers.CosineHemisphere)()
        self.pixel_width = self.width / self.pixels[0]
        self.pixel_height = self.height / self.pixels[1]
        self.area = self.pixel_width * self.pixel_height
        self.etendue = np.pi * self.area
        aperture = samplers.RectangleSampler(self.pixel_width, self.pixel_height)
        super().__init__(transform, sampling, own, sampling == "targeted", aperture, targets)

    def _with(self, sampling):
        targets = self.targets if sampling == "targeted" else None
        if self.kind == "pixel":
            return Pixel(self.width, self.height, sampling, self.transform, targets)
        return CCDArray(self.pixels, self.width, self.height, sampling, self.transform, targets)

    def _cell_layout(self):
        return self.pixels[0], self.pixel_width, self.pixel_height, -0.5 * self.width, 0.5 * self.height


class Pixel(CCDArray):
    """A single rectangular pixel ``width`` x ``height`` (m) collecting from the hemisphere below -Z."""

    kind = "pixel"
    imaging = False

    def __init__(self, width, height, sampling="cosine", transform=None, targets=None):
        super().__init__((1, 1), width, height, sampling, transform, targets)


class Fibre(ApertureObserver):
    """An optical fibre face: disk of ``radius`` (m), acceptance cone of half-angle ``acceptance_angle``.

    ``acceptance_angle`` in rad, (0, pi/2]. ``sampling``: "cone" (uniform cone) or "targeted" (aimed at
    the emitters named in ``targets``, default all light-sampling targets).
    G = pi A sin^2(theta_max).
    """

    kind = "fibre"

    def __init__(self, radius, acceptance_angle, sampling="cone", transform=None, targets=None):
        self.radius = arguments.positive("radius", radius)
        theta = arguments.real("acceptance_angle", acceptance_angle, "rad")
        if not 0 < theta <= np.pi / 2:
            raise ValueError(f"acceptance_angle must be in (0, pi/2] rad, got {acceptance_angle!r}")
        if sampling not in ("cone", "targeted"):
            raise ValueError(f"sampling must be 'cone' or 'targeted', got {sampling!r}")
        self.acceptance = theta
        self.area = np.pi * self.radius**2
        # sin^2(theta) = 4 s (1 - s) with s = sin^2(theta/2): exact for tiny angles.
        s = np.sin(0.5 * theta) ** 2
        self.etendue = np.pi * self.area * 4.0 * s * (1.0 - s)
        own = samplers.UniformCone(theta)
        super().__init__(transform, sampling, own, sampling == "targeted", samplers.DiskSampler(self.radius),
                         targets)

    strategies = ("cone", "targeted")

    def _with(self, sampling):
        targets = self.targets if sampling == "targeted" else None
        return Fibre(self.radius, self.acceptance, sampling, self.transform, targets)
