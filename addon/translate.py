"""Blender depsgraph -> Étendue engine scene.

:func:`translate` reads an evaluated depsgraph (RENDER inside a render engine, or VIEWPORT from
``context.evaluated_depsgraph_get()``) and returns a :class:`Translation`: the engine
:class:`~etendue.engine.Scene` in metres, the observer objects, the scene camera and one-line warnings
about everything that had to be approximated.

Units
    Lengths are Blender units (BU) times ``unit_settings.scale_length`` (metres per BU; a stored 0 is
    read as 1). Cycles ignores ``scale_length``; Étendue does not, so with scale_length != 1 its
    irradiances differ from Cycles' by 1 / scale_length^2. Geometry keeps its local BU coordinates and
    is placed by ``s M`` (:func:`to_metres`): world metres = s (M @ v_local).

Band-less Blender quantities
    Blender's watts, W/m^2 and colours carry no wavelength information. A quantity Q (W, W/sr, W/m^2,
    W/m^2/sr ...) of linear Rec.709 colour c becomes the spectral function
    ``rgb_to_spectrum(c).scaled(Q / 400)`` per nm: Q spread over the 400 nm wide reference band
    :data:`REFERENCE_BAND_NM` = 380-780 nm, the band over which the engine's RGB <-> spectrum
    conversions are defined (an equal-energy spectrum is white there). So a white Emission of
    strength S has the flat radiance S / 400 W/m^2/sr/nm, integrates to S W/m^2/sr over 380-780 nm and
    converts back to RGB (S, S, S) with ``spectrum_to_linear_rec709(values) * 400``. Outside the band
    the Jakob-Hanika spectra continue with their end values, so an observation band reaching beyond
    380-780 nm collects more than Q.

Lights (Cycles' radiometric definitions; P = energy 2^exposure times the colour, per channel)
    * point, radius r = 0: ``PointLight`` of intensity I = P / (4 pi) W/sr (P / pi with normalize off).
    * point, r > 0, soft falloff off: an emitting sphere of radius r (m) with radiance
      L = P / (4 pi^2 r^2) (P / pi with normalize off). Blender lights are invisible to camera rays by
      default; the engine's emitters are always visible, which is reported when visible_camera is off.
    * point, r > 0, soft falloff on (Blender's default): approximated by a delta point light of the
      same intensity (pi r^2 L), with a warning.
    * spot: ``PointLight`` with ``SpotProfile(spot_size / 2, spot_blend)``; the intensity is the point
      light's (the cone is not renormalised). A radius > 0 is ignored (warning).
    * area (SQUARE, RECTANGLE, DISK, ELLIPSE): a one-sided emitting Rectangle or Disk (an ellipse is a
      disk scaled by the transform) facing the light's local -Z, of radiance L = P / (pi A), A in m^2
      (sizes x object scale x scale_length; pi/4 for round shapes), or P / pi with normalize off.
      spread < pi is not supported: treated as Lambertian (warning).
    * sun: ``DistantLight`` of irradiance E = strength 2^exposure along the light's -Z with angular
      radius angle / 2 (E pi sin^2(angle / 2) with normalize off and angle > 0).
    * Temperature (use_temperature): the colour is multiplied by Blender's ``Light.temperature_color``
      (luminance-normalised RGB, as Cycles does). Without that property (older Blender), by the
      linear Rec.709 colour of a Planck spectrum over 380-780 nm scaled to luminance 1.
    * The point/spot radius is ``shadow_soft_size`` x scale_length (Cycles ignores the object scale
      for it).

Materials (the Cycles output of the node tree; the shader linked to Surface)
    A shader is what Cycles makes of it, a sum of weighted closures: BSDFs f = sum w_j f_j (an engine
    ``Mix`` of constant weights; zero weights are dropped and a single BSDF of weight 1 is used as it
    is) and an emission summed in RGB (colour x strength x weight) before it becomes a two-sided
    emitted spectrum. Roughness r is the GGX width alpha = r^2 (r clipped to [0, 1]; 0: smooth). Every
    microfacet distribution (GGX, Multiscatter GGX, Beckmann, Ashikhmin-Shirley) is traced as
    single-scattering GGX, whose rough lobes lose the energy of multiple scattering between microfacets.

    * Emission: radiance colour x strength.
    * Principled BSDF, with alpha a, metallic m and transmission t (Transmission Weight), each clipped
      to [0, 1]: f = a [m Metal + (1 - m) (t Glass + (1 - t) Diffuse)] + (1 - a) Transparent(1), as
      Cycles layers them; Emission Color x Emission Strength x a is emitted.
      Metal: a ``Conductor`` of normal-incidence reflectance = the base colour's reflectance spectrum
      (:func:`conductor_index`) and width alpha. Glass: ``Dielectric(IOR, alpha)``; Cycles tints its
      transmission by sqrt(base colour), the engine's dielectric has no tint: a non-white base colour
      gives a warning. Diffuse: Lambertian of the base colour (clipped to [0, 1]). Cycles also puts a
      dielectric specular layer over the diffuse base (normal reflectance ((IOR - 1)/(IOR + 1))^2 x
      2 Specular IOR Level: 4 % at the defaults, rising to 1 at grazing): it is NOT traced, for any
      setting, without a warning (every default material has it). Warned (one line per node listing
      them) when not at their defaults, and ignored: Diffuse Roughness, Subsurface Weight, Specular IOR
      Level, Specular Tint (the metal's F82 tint and the glass's reflection tint), Anisotropic,
      Transmission Dispersion Scale, Coat Weight, Sheen Weight, Thin Film Thickness and Thin Wall.
    * Metal colour fit (:func:`conductor_index`): Gulbrandsen's (2014) n and k, wavelength by
      wavelength, from F0 and the edge tint F82 = Schlick's reflectance at cos = 1/7, as Cycles maps its
      own F82 metal to n and k for thin films. Cycles' Principled metal is Schlick's F0 + (1 - F0)
      (1 - cos)^5 with the default white Specular Tint (its F82 tint model then has no correction term);
      the fitted conductor has the same normal reflectance, a cosine-weighted hemispherical albedo
      within 0.03 of Schlick's for every F0 and, for F0 > 0.5, reflectances within 0.17 of it at every
      angle. Rejected: the edge tint g = F0 (albedo up to 0.034 off, 0.24 at some angle for F0 > 0.5),
      and k = 0 with n = (1 + sqrt F0)/(1 - sqrt F0), a dielectric whose Brewster dip puts bright
      metals up to 0.5 below Schlick near grazing incidence. The engine's conductor averages n and k
      over each bin, so a bin's normal reflectance is the bin average of the colour's spectrum only to
      second order in the bin width: in 10 nm bins within 2e-4 for colour (0.9, 0.6, 0.3), 3e-3 for
      (0.2, 0.8, 0.1), 3e-2 for pure red (exact point by point).
    * Diffuse BSDF: Lambertian (a roughness > 0, Oren-Nayar in Cycles, is ignored with a warning).
    * Glossy BSDF: Cycles' Glossy has no Fresnel term (it reflects the colour at every angle). Roughness
      0: ``Mirror`` of the colour, as Cycles does. Roughness > 0: the engine has no GGX lobe without
      Fresnel, so a GGX conductor fitted to the colour (:func:`conductor_index`): the same normal
      reflectance, brighter towards grazing incidence (albedo up to 0.07 above the colour's), no
      warning. Anisotropy is ignored (warning).
    * Glass BSDF: ``Dielectric(IOR, alpha)``; a non-white colour is ignored with a warning.
      Refraction BSDF: the same dielectric, with a warning: its Fresnel reflection is traced too (Cycles'
      Refraction BSDF only refracts).
    * Transparent BSDF: ``Transparent(colour)``; Translucent BSDF: ``ThinLambertian(0, colour)``.
    * Mix Shader (Fac clipped to [0, 1]: weights 1 - Fac and Fac) and Add Shader (1 and 1) of any of
      these, recursively, emission included; an unlinked shader input adds nothing.
    * Any other shader node: Lambertian grey 0.8 with a warning naming it; nothing linked to Surface:
      black. No material: Lambertian 0.8 (Blender's default surface); a 4.x material not using nodes:
      Lambertian of its diffuse colour.
    * Nodes linked into inputs (textures, Fresnel, Layer Weight, normal maps ...) are not evaluated:
      the inputs keep their unlinked default values, with one warning per material and linked node,
      listing the inputs it feeds. Warnings are per material: objects sharing one add none.
    * ``Material.etendue.surface`` other than NODES replaces the BSDF (the nodes still give the
      emission): LIBRARY_METAL ``Conductor(*optical_data.metal(name), alpha)``; LIBRARY_GLASS a
      ``Dielectric`` of the glass's Sellmeier index (dispersive: paths that meet it are traced at one
      wavelength, see the engine's integrator); TABULATED a ``Conductor`` of the 'nm:n:k, ...' table
      ``index_table`` (wavelengths beyond the table raise). ``roughness`` r gives alpha = r^2.
    * ``Material.etendue.emission_spectrum`` other than NODES replaces the emitted spectrum (FLAT,
      BLACKBODY temperature x scale, TABULATED 'nm:value, ...'), keeping the BSDF.

World
    A Background node linked to the world output gives the uniform background colour x strength.

Volumes (the shader linked to Volume; Cycles' definitions, kernel/svm/closure.h)
    A volume shader is a sum of closures with RGB coefficients per BU (Cycles' densities are per unit
    length); each becomes a spectrum (the colour spectrum of the RGB triple, :func:`reflectance`'s
    fit, times its largest component) divided by scale_length: per metre. Emission (W/m^2/sr per BU per
    channel) is spread over the reference band like any band-less quantity: ``spectral(Q, c) / s``
    W/m^3/sr/nm. Coefficients below 0 read as 0.

    * Volume Absorption: sigma_a = Density (1 - Color). Volume Scatter: sigma_s = Density Color,
      Henyey-Greenstein of the Anisotropy (|g| clamped to 1 - 1e-3 as Cycles does); its other phase
      functions (Fournier-Forand, Draine, Rayleigh, Mie) are traced as HG of the Anisotropy input, with
      a warning. Volume Coefficients: the absorption, scattering and emission coefficients as given.
    * Principled Volume (d Density, c Color, a Absorption Color): sigma_s = d c, sigma_a = d max(1 - c, 0)
      max(1 - sqrt(a), 0), HG of the Anisotropy; emission Emission Color x Emission Strength (not scaled
      by the density); with Blackbody Intensity b > 0 and Temperature T, Cycles' blackbody radiance
      I = 1e-6 (sigma_SB / pi) ((1 - b) + b T^4) per BU (it tints the luminance-normalised colour of T
      with Blackbody Tint). Étendue gives I Planck's shape at T, normalised to integrate to I over
      380-780 nm (the band-less convention, so visible brightness follows Cycles), times the tint's
      spectrum. Over all wavelengths that is I / f, not Cycles' Stefan-Boltzmann total I: f, Planck's
      fraction in 380-780 nm, is 1.7e-3 at 1500 K, 0.13 at 3000 K, 0.47 at 6000 K. (The physical
      alternative, B_T(lambda) I / (sigma_SB T^4 / pi), would make flames 1 / f dimmer than Cycles in the
      visible.) Color Attribute is ignored (warning).
    * Emission on Volume: uniform emission Color x Strength. Add Shader: coefficients and emission add;
      Mix Shader: (1 - Fac) first + Fac second. The HG g of several scattering closures is their mean
      weighted by mean scattering coefficient (an approximation: a sum of HG lobes is not an HG lobe).
    * Any other node on Volume (a surface BSDF, a texture ...): traced as clear, warned; nodes linked into
      inputs keep the unlinked default value, warned as for surfaces.
    * The medium is the material's ``interior``: with nothing on Surface the surface is an index-matched
      boundary (Cycles: transparent), crossed unchanged; with a BSDF the medium lies inside it (a
      Principled glass with a volume: ``Dielectric`` around the medium); a linked Surface with no BSDF
      (black or emission only) is opaque and its volume is dropped (warning). Closed meshes with normals
      pointing out bound their medium. The World's Volume is the scene's world medium (Scene.medium);
      its emission is dropped (warning) unless it absorbs or scatters in every channel.
    * Volume objects (file-backed OpenVDB, :mod:`.volumes`): the medium fills an index-matched box, the
      union of the voxel boxes of the grids the material reads (Cycles bounds a volume object by them and
      renders nothing if the shader reads no grid: skipped with a warning); the material's Surface, if
      any, applies to the box (Cycles shades its generated bounding mesh). Grids are read by geometry
      Attribute nodes (Fac) driving Density, Strength, Emission Strength or Blackbody Intensity, and by
      the Principled Volume's Density Attribute (when Density > 0) and Temperature Attribute (when
      Blackbody Intensity > 0); a missing grid reads 0 (a missing Density Attribute grid: 1), as in
      Cycles. The engine's absorption and scattering are homogeneous: a grid-driven density is traced at
      its mean over the grid's active box (warning). Emission driven by a grid is exact per voxel (the
      medium's ``emission_grid``); a Temperature Attribute T(x) keeps each voxel's radiance I(T(x)) (the
      (1 - b) term, 1e-6 sigma_SB / pi ~ 1.8e-14 W/m^2/sr, dropped) with the colour of the radiance-weighted
      mean temperature (warning). One emission field per medium (the first; warning). Coefficients of
      object-space volumes (``render.space`` OBJECT, the default) are divided by |L (1, 1, 1) / sqrt 3|,
      L the object's linear transform (Cycles' object_volume_density). Uniform emission fills the box of
      the voxels; Cycles' fills its bounding mesh, thicker by ~1 voxel (5.3) or ~7 (4.5) in a test.

Objects
    Evaluated meshes (modifiers applied) are read once per evaluated mesh datablock and instanced by
    transform: linked duplicates, collection instances and geometry-nodes instances share one
    :class:`~etendue.engine.TriangleMesh` per material slot. ``Object.etendue.shape`` replaces the mesh
    by an exact Sphere / Disk / Rectangle fitted to the local bounding box, ``Object.etendue.light_target``
    sets the primitive's ``target``. Objects whose ``etendue.observer.kind`` is not NONE are observers,
    never geometry. Volume objects become a box holding their medium (Volumes, above), per instance. A
    VIEWPORT depsgraph still holds objects disabled for rendering; they are skipped here (``hide_render``
    of the object, of its instancer, or of every collection holding it).

Bad values (one object or value never sinks the render; each is warned, naming the object or material)
    An object (mesh, light or volume) whose world matrix is singular (a zero scale on an axis) or holds
    NaN or infinity is skipped, and so is a mesh with a NaN or infinite vertex on a face. A NaN or
    infinite node input (a colour channel, a strength) reads as 0; a negative emission strength emits
    nothing (as in Cycles). NaN voxels of a grid read as 0 (:mod:`.volumes`).
"""

import math
import re
from dataclasses import dataclass, field
from functools import lru_cache, partial

import bpy
import numpy as np

from ..engine import (Band, BlackbodySpectrum, Conductor, ConstantSpectrum, DegenerateMeshError, Dielectric,
                      Disk, DistantLight, Lambertian, Material, Mirror, Mix, PointLight, Primitive, Rectangle,
                      Scene, SpectralFunction, Sphere, SpotProfile, TabulatedSpectrum, ThinLambertian,
                      Transform, Transparent, TriangleMesh)
from ..engine.spectral import optical_data
from ..engine import translate as translate_to  # translate() here is the depsgraph one
from ..engine.spectral.colour import rgb_to_spectrum, spectrum_to_linear_rec709
from ..engine.media.medium import Medium
from ..engine.spectral.optical_data import BoundedTable, fitted_conductor
from ..engine.spectral.spectrum import ProductSpectrum, SumSpectrum
from ..engine.media.voxels import VoxelGrid
from . import volumes

REFERENCE_BAND_NM = (380.0, 780.0)
"""The band (nm) over which band-less Blender quantities are spread, and RGB <-> spectrum is defined."""
REFERENCE_WIDTH_NM = REFERENCE_BAND_NM[1] - REFERENCE_BAND_NM[0]
"""400 nm: a Blender quantity Q becomes Q / 400 per nm."""

DEFAULT_GREY = 0.8
"""Reflectance of objects without a material and of unsupported shader nodes (Blender's default grey)."""

MESH_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META"}
# Rotation by pi about local X: the engine's planar shapes face +Z, Blender area lights emit along -Z.
_FLIP_Z = Transform(np.diag([1.0, -1.0, -1.0, 1.0]))
_REC709_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


@dataclass
class Translation:
    """The result of :func:`translate`.

    ``scene``: the engine scene (metres). ``observers``: an :class:`ObserverEntry`
    ``(name, object, matrix_world)`` per observer object (the matrix a copy, BU). ``metres_per_unit``: the
    scene's scale_length (1.0 when it reads 0). ``camera``: the evaluated scene camera or None.
    ``warnings``: one-line strings, no duplicates.
    """

    scene: Scene
    observers: list = field(default_factory=list)
    metres_per_unit: float = 1.0
    camera: object = None
    warnings: list = field(default_factory=list)


class ObserverEntry(tuple):
    """``(name, object, matrix_world)`` of an observer in the depsgraph.

    ``object`` is the evaluated object (``settings`` gives its current ``etendue.observer``); ``matrix_world``
    is a copy (``mathutils.Matrix``, BU) of the instance's world matrix, taken before the depsgraph
    iterator moved on (for instances it differs from ``object.matrix_world``).
    ``transform(metres_per_unit)`` gives the engine transform.
    """

    def __new__(cls, name, obj, matrix_world):
        return super().__new__(cls, (name, obj, matrix_world))

    @property
    def name(self):
        return self[0]

    @property
    def object(self):
        return self[1]

    @property
    def matrix_world(self):
        return self[2]

    @property
    def settings(self):
        """The current ``etendue.observer`` settings, read from the original object.

        Read them here rather than from ``object``: editing Étendue properties from Python does not
        tag the object for the depsgraph, so the evaluated copy of a reused VIEWPORT depsgraph keeps
        the old values until something else (a move, ``update_tag()``) re-evaluates it.
        """
        return _settings(self[1]).observer

    def transform(self, metres_per_unit):
        return to_metres(self.matrix_world, metres_per_unit)


def to_metres(matrix_world, metres_per_unit):
    """Engine :class:`Transform` of a Blender 4x4 world matrix (BU), mapping local BU to world metres.

    world_m = s (M @ v_local_BU) with s = ``metres_per_unit``: both the linear part (rotation and
    object scale) and the translation are multiplied by s. Geometry given in local BU (mesh vertices,
    shape sizes) is thus placed and sized in metres; observers keep only the rotation and the
    (metre) translation of it, lights their origin and axes.
    """
    m = np.array(matrix_world, dtype=np.float64).reshape(4, 4)
    s = float(metres_per_unit)
    if not (math.isfinite(s) and s > 0):
        raise ValueError(f"metres_per_unit must be finite and > 0, got {metres_per_unit!r}")
    m[:3, :] *= s
    return Transform(m)


def spectral(quantity, rgb):
    """The spectral function of a band-less quantity ``quantity`` of linear Rec.709 colour ``rgb``.

    ``rgb_to_spectrum(rgb).scaled(quantity / 400)``: per nm, spread over the reference band (module
    docstring). Negative colour components are clipped to 0.
    """
    return _colour_spectrum(_rgb_key(rgb)).scaled(float(quantity) / REFERENCE_WIDTH_NM)


def reflectance(rgb):
    """Spectral reflectance of a colour clipped to [0, 1]."""
    return _colour_spectrum(_rgb_key(np.clip(np.asarray(rgb, dtype=np.float64)[:3], 0.0, 1.0)))


def _rgb_key(rgb):
    values = np.asarray(tuple(rgb)[:3], dtype=np.float64)
    values = np.where(np.isfinite(values), values, 0.0)
    return tuple(float(v) for v in np.maximum(values, 0.0))


@lru_cache(maxsize=4096)
def _colour_spectrum(rgb):
    return rgb_to_spectrum(rgb)


def blackbody_rgb(temperature_K):
    """Linear Rec.709 colour of a Planck spectrum over 380-780 nm, scaled to luminance 1 (fallback of
    ``Light.temperature_color``)."""
    band = Band(*REFERENCE_BAND_NM, 400)
    rgb = spectrum_to_linear_rec709(BlackbodySpectrum(temperature_K).bin_average(band), band)
    rgb = np.maximum(rgb, 0.0)
    return rgb / float(_REC709_LUMINANCE @ rgb)


class _Warnings:
    """Collects unique one-line warnings into a caller's list."""

    def __init__(self, target):
        self.list = target if target is not None else []
        self._seen = set(self.list)

    def __call__(self, message):
        if message not in self._seen:
            self._seen.add(message)
            self.list.append(message)


def _settings(idblock):
    """``idblock.etendue`` read from the original datablock (evaluated copies of a reused VIEWPORT
    depsgraph are not refreshed when only Étendue's properties change); None if not registered."""
    original = getattr(idblock, "original", None) or idblock
    return getattr(original, "etendue", None)


def _observer_kind(obj):
    settings = _settings(obj)
    observer = getattr(settings, "observer", None) if settings is not None else None
    return getattr(observer, "kind", "NONE") if observer is not None else "NONE"


# ----------------------------------------------------------------------------------------------------
# Materials

_WHITE = (1.0, 1.0, 1.0)


def roughness_alpha(roughness):
    """GGX width alpha = r^2 of a Blender roughness r (clipped to [0, 1] as Cycles does; 0 is smooth)."""
    return float(np.clip(roughness, 0.0, 1.0)) ** 2


def conductor_index(rgb):
    """(n, k) spectral functions of a conductor whose normal-incidence reflectance is ``reflectance(rgb)``
    (:func:`~etendue.engine.spectral.optical_data.fitted_conductor`)."""
    return fitted_conductor(reflectance(rgb))


def _linked_output(socket):
    """The output socket feeding ``socket`` (through reroutes and unmuted links), or None."""
    seen = 0
    while socket is not None and socket.is_linked and seen < 64:
        links = [link for link in socket.links if not getattr(link, "is_muted", False)]
        if not links:
            return None
        if links[0].from_node.bl_idname != "NodeReroute":
            return links[0].from_socket
        node = links[0].from_node
        socket = node.inputs[0] if node.inputs else None
        seen += 1
    return None


def _follow(socket):
    """The node feeding ``socket`` (through reroutes and unmuted links), or None."""
    output = _linked_output(socket)
    return None if output is None else output.node


def _linked_to_output(idblock, kind, name):
    """The node linked to input ``name`` of the active ``kind`` output of a material / world using nodes."""
    if not _nodes_in_use(idblock):
        return None
    output = _output_node(idblock.node_tree, kind)
    return _follow(output.inputs[name]) if output is not None else None


def _output_node(tree, kind):
    getter = getattr(tree, "get_output_node", None)
    if getter is not None:
        node = getter("CYCLES")
        if node is not None:
            return node
    outputs = [n for n in tree.nodes if n.bl_idname == kind]
    active = [n for n in outputs if getattr(n, "is_active_output", False)]
    return (active or outputs or [None])[0]


def _nodes_in_use(idblock):
    """Whether a material / world uses its node tree (always in Blender 5; ``use_nodes`` in 4.x)."""
    if idblock.node_tree is None:
        return False
    if bpy.app.version < (5, 0, 0):
        return bool(idblock.use_nodes)
    return True


def _text(value):
    """A number or colour for a warning: 0.3, (0.8, 0.2, 0.1)."""
    if isinstance(value, tuple):
        return "(" + ", ".join(f"{v:.3g}" for v in value) + ")"
    return f"{value:.3g}"


def _socket_value(socket):
    """A socket's unlinked value: a float (booleans 0 / 1), or a colour's (r, g, b)."""
    value = socket.default_value
    return tuple(value)[:3] if hasattr(value, "__len__") else float(value)


class _Notes:
    """The warnings about one material or world, prefixed with its name.

    Calling it warns at once. Nodes linked into the inputs of supported nodes (textures, Fresnel, normal
    maps ...) are collected by :meth:`feeds` and reported by :meth:`flush`: one warning per node, listing
    every input it feeds.
    """

    def __init__(self, owner, warn):
        self.owner, self.warn = owner, warn
        self.fed = {}

    def __call__(self, message):
        self.warn(f"{self.owner}: {message}")

    def feeds(self, source, target):
        self.fed.setdefault(f"node '{source.name}' ({source.bl_idname})", {})[target] = None

    def flush(self):
        for node, targets in self.fed.items():
            self(f"{node} is not supported: traced with the unlinked default value of {', '.join(targets)}")
        self.fed.clear()


class _Inputs:
    """A supported node's unlinked input values; reports the nodes linked into its inputs to ``notes``.

    ``fields``: the :class:`~etendue.addon.volumes.FileGrids` of a Volume object (None elsewhere). There, a
    geometry Attribute node's Fac linked into one of :data:`_FIELD_INPUTS` reads the grid of its name
    (:meth:`field`) instead of being reported.
    """

    def __init__(self, node, notes, fields=None):
        self.node, self.notes, self.fields = node, notes, fields
        self.grids = {}
        for socket in node.inputs:
            output = _linked_output(socket) if socket.enabled and socket.type != "SHADER" else None
            grid_name = _attribute_read(output) if fields is not None and socket.name in _FIELD_INPUTS else None
            if grid_name is not None:
                self.grids[socket.name] = (grid_name, fields.grid(grid_name))
            elif output is not None:
                notes.feeds(output.node, f"input '{socket.name}' of '{node.name}'")

    def colour(self, name, default=(0.8, 0.8, 0.8)):
        """Input ``name``'s (r, g, b); a NaN or infinite channel is noted and read as 0."""
        return self._finite(name, default)

    def value(self, name, default=0.0):
        """Input ``name``'s value; NaN or infinite is noted and read as 0."""
        return self._finite(name, default)

    def strength(self, name, default=1.0):
        """An emission strength: negative is noted and emits nothing (Cycles emits nothing either)."""
        value = self.value(name, default)
        if value < 0:
            self.note(f"{name} {value:.4g} is negative: emits nothing")
            return 0.0
        return value

    def _finite(self, name, default):
        socket = self.node.inputs.get(name)
        if socket is None:
            return default
        value = _socket_value(socket)
        channels = np.atleast_1d(np.asarray(value, dtype=np.float64))
        if np.all(np.isfinite(channels)):
            return value
        self.note(f"input '{name}' is {_text(value)}, not a finite number: read as 0 where not finite")
        finite = np.where(np.isfinite(channels), channels, 0.0)
        return tuple(float(v) for v in finite) if isinstance(value, tuple) else float(finite[0])

    def field(self, name, default=0.0):
        """(value, (grid name, VoxelGrid) or None) of input ``name``: 1 and the grid that drives it, 0 for
        a grid the volume lacks (as Cycles reads a missing attribute), else its unlinked value and None."""
        if name not in self.grids:
            return self.value(name, default), None
        grid_name, grid = self.grids[name]
        return (0.0, None) if grid is None else (1.0, (grid_name, grid))

    def attribute(self, name):
        """(grid name, VoxelGrid) of the grid the string input ``name`` (a Principled Volume attribute)
        names, or None (no such grid, or not a Volume object)."""
        socket = self.node.inputs.get(name)
        if self.fields is None or socket is None or not socket.default_value:
            return None
        grid = self.fields.grid(socket.default_value, quiet=True)
        return None if grid is None else (socket.default_value, grid)

    def note(self, message):
        self.notes(f"{self.node.bl_label} '{self.node.name}': {message}")

    def ignored(self, *defaults):
        """One note listing the inputs of ``defaults`` ((name, default value) pairs) the tracer ignores
        that are not at their default value (inputs this Blender version lacks are skipped)."""
        changed = []
        for name, default in defaults:
            socket = self.node.inputs.get(name)
            if socket is not None and socket.enabled and not np.allclose(_socket_value(socket), default, atol=1e-6):
                changed.append(f"{socket.name} {_text(_socket_value(socket))}")
        if changed:
            self.note(f"{', '.join(changed)} not traced (ignored)")


def _emitted(rgb):
    """The emitted spectrum of an RGB radiance (W/m^2/sr per channel), None if black."""
    rgb = np.where(np.isfinite(rgb), rgb, 0.0)
    return spectral(1.0, rgb) if rgb.max() > 0 else None


@dataclass
class _Surface:
    """A shader as Cycles sums its closures: emitted RGB radiance and (weight, BSDF) terms, weights > 0."""

    emission: np.ndarray = field(default_factory=lambda: np.zeros(3))
    terms: tuple = ()

    @classmethod
    def of(cls, *weighted):
        """The terms of (weight, make) pairs whose weight is > 0, ``make()`` building the BSDF."""
        return cls(terms=tuple((w, make()) for w, make in weighted if w > 0))

    def scaled(self, weight):
        return _Surface(self.emission * weight, tuple((w * weight, b) for w, b in self.terms if w * weight > 0))

    def __add__(self, other):
        return _Surface(self.emission + other.emission, self.terms + other.terms)

    def bsdf(self):
        """None (black), the BSDF itself when there is one of weight 1, else their :class:`Mix`."""
        if not self.terms:
            return None
        if len(self.terms) == 1 and self.terms[0][0] == 1.0:
            return self.terms[0][1]
        return Mix([b for _, b in self.terms], [w for w, _ in self.terms])


def _one(bsdf):
    return _Surface(terms=((1.0, bsdf),))


def _shader(socket, inputs):
    """The :class:`_Surface` of the shader linked to ``socket`` of ``inputs``' node (empty if none is)."""
    node = _follow(socket)
    return _Surface() if node is None else _convert_shader(node, inputs.notes)


def _convert_shader(node, notes):
    convert = _SHADERS.get(node.bl_idname)
    if convert is None:
        notes(f"shader node '{node.name}' ({node.bl_idname}) is not supported: traced as Lambertian grey "
              f"{DEFAULT_GREY}")
        return _one(Lambertian(DEFAULT_GREY))
    return convert(_Inputs(node, notes))


def _emission(inputs):
    return _Surface(np.asarray(inputs.colour("Color", _WHITE)) * inputs.strength("Strength"))


def _diffuse(inputs):
    inputs.ignored(("Roughness", 0.0))
    return _one(Lambertian(reflectance(inputs.colour("Color"))))


def _glossy(inputs):
    inputs.ignored(("Anisotropy", 0.0))
    colour, alpha = inputs.colour("Color"), roughness_alpha(inputs.value("Roughness", 0.5))
    return _one(Conductor(*conductor_index(colour), alpha=alpha) if alpha > 0 else Mirror(reflectance(colour)))


def _dielectric(inputs):
    """Dielectric of the node's IOR (at least 1e-5, as in Cycles) and roughness."""
    return Dielectric(max(inputs.value("IOR", 1.5), 1e-5), alpha=roughness_alpha(inputs.value("Roughness")))


def _untinted(inputs, name):
    colour = inputs.colour(name, _WHITE)
    if not np.allclose(colour, _WHITE, atol=1e-6):
        inputs.note(f"{name} {_text(colour)} does not tint the glass (the engine's dielectric has no tint): "
                    "traced as clear")


def _glass(inputs):
    inputs.ignored(("Anisotropy", 0.0), ("Thin Film Thickness", 0.0))
    _untinted(inputs, "Color")
    return _one(_dielectric(inputs))


def _refraction(inputs):
    inputs.note("traced as a dielectric interface with its Fresnel reflection (Blender's Refraction BSDF "
                "has none)")
    _untinted(inputs, "Color")
    return _one(_dielectric(inputs))


def _transparent(inputs):
    return _one(Transparent(reflectance(inputs.colour("Color", _WHITE))))


def _translucent(inputs):
    return _one(ThinLambertian(0.0, reflectance(inputs.colour("Color"))))


def _mix(inputs, branch=_shader):
    """(1 - Fac) first + Fac second; ``branch(socket, inputs)`` converts a shader input."""
    fac = float(np.clip(inputs.value("Fac", 0.5), 0.0, 1.0))
    first, second = (branch(socket, inputs) for socket in inputs.node.inputs[1:3])
    return first.scaled(1.0 - fac) + second.scaled(fac)


def _add(inputs, branch=_shader):
    first, second = (branch(socket, inputs) for socket in inputs.node.inputs[0:2])
    return first + second


# Principled inputs the tracer ignores, with their defaults (a warning lists those set otherwise).
_PRINCIPLED_IGNORED = (("Diffuse Roughness", 0.0), ("Subsurface Weight", 0.0), ("Specular IOR Level", 0.5),
                       ("Specular Tint", _WHITE), ("Anisotropic", 0.0), ("Transmission Dispersion Scale", 0.0),
                       ("Coat Weight", 0.0), ("Sheen Weight", 0.0), ("Thin Film Thickness", 0.0),
                       ("Thin Wall", 0.0))


def _principled(inputs):
    """a [m Metal + (1 - m) (t Glass + (1 - t) Diffuse)] + (1 - a) Transparent(1), emission x a."""
    inputs.ignored(*_PRINCIPLED_IGNORED)
    base, alpha = inputs.colour("Base Color"), roughness_alpha(inputs.value("Roughness", 0.5))
    a, m, t = (float(np.clip(inputs.value(name, default), 0.0, 1.0))
               for name, default in (("Alpha", 1.0), ("Metallic", 0.0), ("Transmission Weight", 0.0)))
    glass = a * (1.0 - m) * t
    if glass > 0:
        _untinted(inputs, "Base Color")
    surface = _Surface.of((a * m, lambda: Conductor(*conductor_index(base), alpha=alpha)),
                          (glass, lambda: _dielectric(inputs)),
                          (a * (1.0 - m) * (1.0 - t), lambda: Lambertian(reflectance(base))),
                          (1.0 - a, lambda: Transparent(1.0)))
    emission = inputs.colour("Emission Color", _WHITE)
    surface.emission = a * np.asarray(emission) * inputs.strength("Emission Strength", 0.0)
    return surface


_SHADERS = {
    "ShaderNodeEmission": _emission,
    "ShaderNodeBsdfPrincipled": _principled,
    "ShaderNodeBsdfDiffuse": _diffuse,
    "ShaderNodeBsdfGlossy": _glossy,
    "ShaderNodeBsdfAnisotropic": _glossy,
    "ShaderNodeBsdfGlass": _glass,
    "ShaderNodeBsdfRefraction": _refraction,
    "ShaderNodeBsdfTransparent": _transparent,
    "ShaderNodeBsdfTranslucent": _translucent,
    "ShaderNodeMixShader": _mix,
    "ShaderNodeAddShader": _add,
}


# ----------------------------------------------------------------------------------------------------
# Volumes (the shader linked to a material's or world's Volume output)

_FIELD_INPUTS = {"Density", "Strength", "Emission Strength", "Blackbody Intensity"}
"""Volume shader inputs an Attribute node may drive with a Volume object's grid."""
_BLACKBODY_PER_K4 = 5.670373e-8 * 1e-6 / math.pi
"""Cycles' Principled Volume blackbody radiance per K^4 (W/m^2/sr per BU): its Stefan-Boltzmann constant
over pi, times 1e-6 (kernel/svm/closure.h)."""
_MAX_ANISOTROPY = 1.0 - 1e-3  # Cycles clamps |g| to this (volume_henyey_greenstein_setup)


def _attribute_read(output):
    """The name of the grid a geometry Attribute node's Fac ``output`` reads, else None."""
    node = None if output is None else output.node
    if node is None or node.bl_idname != "ShaderNodeAttribute" or output.identifier != "Fac":
        return None
    return node.attribute_name if node.attribute_type == "GEOMETRY" else None


@dataclass(frozen=True)
class _Glow:
    """A volume emission term: a spectrum per nm per BU, times the grid ``grid`` ((name, VoxelGrid)) if any."""

    spectrum: SpectralFunction
    grid: tuple = None

    def scaled(self, weight):
        return _Glow(self.spectrum.scaled(weight), self.grid)


@dataclass
class _Volume:
    """A volume shader as Cycles sums its closures: RGB absorption and scattering coefficients per BU,
    ``g_moment`` = sum of g x mean scattering coefficient over the scattering closures, emission terms."""

    absorption: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scattering: np.ndarray = field(default_factory=lambda: np.zeros(3))
    g_moment: float = 0.0
    glows: tuple = ()

    def scaled(self, weight):
        glows = tuple(glow.scaled(weight) for glow in self.glows) if weight > 0 else ()
        return _Volume(self.absorption * weight, self.scattering * weight, self.g_moment * weight, glows)

    def __add__(self, other):
        return _Volume(self.absorption + other.absorption, self.scattering + other.scattering,
                       self.g_moment + other.g_moment, self.glows + other.glows)


def _scattering(coefficients, g):
    """A scattering closure of RGB ``coefficients`` (per BU, clipped to >= 0) and HG anisotropy ``g``."""
    g = float(np.clip(g, -_MAX_ANISOTROPY, _MAX_ANISOTROPY))
    coefficients = np.maximum(np.asarray(coefficients, dtype=np.float64), 0.0)
    return _Volume(scattering=coefficients, g_moment=g * float(coefficients.mean()))


def _density(inputs, attribute=None):
    """The node's Density (>= 0), times the mean of a grid driving it or named by the input ``attribute``
    (read only when the Density is > 0, as Cycles does): the engine's absorption and scattering are
    homogeneous."""
    value, driver = inputs.field("Density", 1.0)
    value = max(float(value), 0.0)
    named = inputs.attribute(attribute) if attribute is not None and value > 0 else None
    for grid_name, grid in (g for g in (driver, named) if g is not None):
        mean = float(grid.values.mean())
        inputs.note(f"density varies with grid '{grid_name}': traced homogeneous at its mean {mean:.4g} over "
                    "its active box")
        value *= mean
    return value


def _phase(inputs, g):
    phase = getattr(inputs.node, "phase", "HENYEY_GREENSTEIN")
    if phase != "HENYEY_GREENSTEIN":
        inputs.note(f"{phase.replace('_', '-').title()} phase function traced as Henyey-Greenstein of "
                    f"anisotropy {g:.3g}")


def _rgb_glows(rgb, grid=None):
    """The emission term of an RGB radiance per BU (times ``grid``): () if black."""
    rgb = np.asarray(rgb, dtype=np.float64)
    rgb = np.maximum(np.where(np.isfinite(rgb), rgb, 0.0), 0.0)
    return (_Glow(spectral(1.0, rgb), grid),) if rgb.max() > 0 else ()


def _strength_glows(inputs, strength, colour, default):
    value, grid = inputs.field(strength, default)
    if grid is None:
        value = inputs.strength(strength, default)
    return _rgb_glows(np.asarray(inputs.colour(colour, _WHITE)) * value, grid)


def _volume_absorption(inputs):
    """sigma_a = Density (1 - Color) per channel."""
    colour = np.asarray(inputs.colour("Color"))
    return _Volume(absorption=_density(inputs) * np.maximum(1.0 - colour, 0.0))


def _volume_scatter(inputs):
    """sigma_s = Density Color, HG of the Anisotropy."""
    g = inputs.value("Anisotropy")
    _phase(inputs, g)
    return _scattering(_density(inputs) * np.asarray(inputs.colour("Color")), g)


def _volume_coefficients(inputs):
    """The coefficients as given (per BU, per channel)."""
    g = inputs.value("Anisotropy")
    _phase(inputs, g)
    volume = _scattering(inputs.colour("Scatter Coefficients"), g)
    volume.absorption = np.maximum(np.asarray(inputs.colour("Absorption Coefficients")), 0.0)
    volume.glows = _rgb_glows(inputs.colour("Emission Coefficients"))
    return volume


def _volume_emission(inputs):
    """Emission linked to Volume: Color x Strength per BU, uniform (or times the grid driving Strength)."""
    return _Volume(glows=_strength_glows(inputs, "Strength", "Color", 1.0))


def _principled_volume(inputs):
    """sigma_s = d c, sigma_a = d max(1 - c, 0) max(1 - sqrt(a), 0) (d: Density, c: Color, a: Absorption
    Color), HG of the Anisotropy, emission Emission Color x Emission Strength plus the blackbody."""
    if inputs.attribute("Color Attribute") is not None:
        inputs.note("the colour grid is not traced (ignored)")
    density = _density(inputs, "Density Attribute")
    colour = np.maximum(np.asarray(inputs.colour("Color", (0.5, 0.5, 0.5))), 0.0)
    tint = np.sqrt(np.maximum(np.asarray(inputs.colour("Absorption Color", (0.0, 0.0, 0.0))), 0.0))
    volume = _scattering(density * colour, inputs.value("Anisotropy"))
    volume.absorption = density * np.maximum(1.0 - colour, 0.0) * np.maximum(1.0 - tint, 0.0)
    volume.glows = _strength_glows(inputs, "Emission Strength", "Emission Color", 0.0) + _blackbody_glows(inputs)
    return volume


def _blackbody_glows(inputs):
    """Principled Volume's blackbody: radiance (sigma / pi) 1e-6 ((1 - b) + b T^4) per BU (b: Blackbody
    Intensity, T: Temperature) with Planck's shape at T, times the Blackbody Tint (module docstring)."""
    b, grid = inputs.field("Blackbody Intensity")
    if grid is None and b <= 0:
        return ()
    temperature = inputs.value("Temperature", 1000.0)
    hot = inputs.attribute("Temperature Attribute")
    if hot is not None and grid is not None:
        inputs.note(f"temperature grid '{hot[0]}' ignored (the blackbody intensity already varies with a grid)")
    elif hot is not None:
        temperature, grid = _temperature_field(inputs, temperature, hot)
    visible = BlackbodySpectrum(temperature).integral(*REFERENCE_BAND_NM) if temperature > 0 else 0.0
    if not visible > 0:
        inputs.note(f"no blackbody emission traced at {temperature:.4g} K (none over 380-780 nm)")
        return ()
    radiance = _BLACKBODY_PER_K4 * (b * temperature**4 + (0.0 if grid is not None else 1.0 - b))
    shape = BlackbodySpectrum(temperature, radiance / visible)
    tint = _colour_spectrum(_rgb_key(inputs.colour("Blackbody Tint", _WHITE)))
    spectrum = shape.scaled(tint.value) if tint.is_constant else ProductSpectrum(shape, tint)
    return (_Glow(spectrum, grid),)


def _temperature_field(inputs, temperature, hot):
    """(T_ref, (name, VoxelGrid of (T(x) / T_ref)^4)) for T(x) = Temperature x the grid ``hot``: each
    voxel keeps its blackbody radiance, all take the colour of the radiance-weighted mean T_ref."""
    grid_name, grid = hot
    kelvin = max(temperature, 0.0) * grid.values
    fourth = kelvin**4
    if not fourth.sum() > 0:
        return 0.0, None
    reference = float((fourth * kelvin).sum() / fourth.sum())
    inputs.note(f"temperature varies with grid '{grid_name}': every voxel's blackbody colour taken at "
                f"{reference:.0f} K (the radiance-weighted mean), its radiance kept")
    return reference, (f"{grid_name} (T^4)", VoxelGrid((kelvin / reference) ** 4, grid.lower, grid.upper))


def _convert_volume(node, notes, fields=None):
    """The :class:`_Volume` of a volume shader node (``fields``: a Volume object's grids, or None)."""
    convert = _VOLUME_SHADERS.get(node.bl_idname)
    if convert is None:
        notes(f"volume shader node '{node.name}' ({node.bl_idname}) is not supported: traced as clear")
        return _Volume()
    return convert(_Inputs(node, notes, fields))


def _volume_branch(socket, inputs):
    node = _follow(socket)
    return _Volume() if node is None else _convert_volume(node, inputs.notes, inputs.fields)


_VOLUME_SHADERS = {
    "ShaderNodeVolumeAbsorption": _volume_absorption,
    "ShaderNodeVolumeScatter": _volume_scatter,
    "ShaderNodeVolumePrincipled": _principled_volume,
    "ShaderNodeVolumeCoefficients": _volume_coefficients,
    "ShaderNodeEmission": _volume_emission,
    "ShaderNodeMixShader": partial(_mix, branch=_volume_branch),
    "ShaderNodeAddShader": partial(_add, branch=_volume_branch),
}


def _emission_fields(glows):
    """{grid name (None: uniform): (summed spectrum, VoxelGrid or None)} of emission terms, first seen first."""
    grouped = {}
    for glow in glows:
        key = None if glow.grid is None else glow.grid[0]
        grouped.setdefault(key, (glow.grid, []))[1].append(glow.spectrum)
    return {key: (spectra[0] if len(spectra) == 1 else SumSpectrum(spectra), None if grid is None else grid[1])
            for key, (grid, spectra) in grouped.items()}


def _coefficient(rgb, per_unit):
    return _colour_spectrum(_rgb_key(rgb)).scaled(per_unit)


def _medium(volume, per_unit, notes, bounded=True):
    """The engine :class:`Medium` of a :class:`_Volume`; ``per_unit`` turns per BU into per metre.

    The HG g of several scattering closures is their mean weighted by mean scattering coefficient. One
    emission field per medium: the first is kept. ``bounded`` False (a world medium): emission needs
    extinction in every channel, or it is dropped.
    """
    fields = _emission_fields(volume.glows)
    if len(fields) > 1:
        names = [("uniform" if key is None else f"grid '{key}'") for key in fields]
        notes(f"volume emission varies with several fields ({', '.join(names)}): only the {names[0]} one "
              "is traced (one emission grid per medium)")
    emission, grid = next(iter(fields.values()), (None, None))
    if emission is not None and not bounded and (volume.absorption + volume.scattering).min() <= 0:
        notes("an emitting world volume must absorb or scatter in every colour channel (its radiance would "
              "be infinite): emission not traced")
        emission = grid = None
    scattering = float(volume.scattering.mean())
    return Medium(absorption=_coefficient(volume.absorption, per_unit),
                  scattering=_coefficient(volume.scattering, per_unit),
                  g=volume.g_moment / scattering if scattering > 0 else 0.0,
                  emission=None if emission is None else emission.scaled(per_unit), emission_grid=grid)


def parse_table(text, owner="table"):
    """Parse ``'nm:value, nm:value, ...'`` into sorted (wavelengths, values) arrays.

    Pairs are separated by commas, semicolons or newlines; within a pair ':' or '=' (whitespace
    around them is ignored, a wavelength may carry an 'nm' suffix). At least two pairs, distinct
    wavelengths > 0, finite values >= 0; otherwise ValueError naming ``owner``.
    """
    wavelengths, (values,) = parse_rows(text, ("value",), owner)
    return wavelengths, values


def parse_rows(text, fields, owner="table"):
    """Parse rows ``'nm:v1:v2, ...'`` with one value per name in ``fields`` (as :func:`parse_table`).

    Returns the sorted wavelengths and a list of one value array per field.
    """
    form = ":".join(("nm",) + tuple(fields))
    items = [item.strip() for item in re.split(r"[,;\n]+", text or "") if item.strip()]
    rows = []
    for item in items:
        parts = re.split(r"\s*[:=]\s*", item)
        if len(parts) != len(fields) + 1:
            raise ValueError(f"{owner}: table entry {item!r} is not '{form}'")
        parts[0] = re.sub(r"\s*nm$", "", parts[0].strip(), flags=re.IGNORECASE)
        try:
            row = [float(part) for part in parts]
        except ValueError:
            raise ValueError(f"{owner}: table entry {item!r} is not '{form}' with numbers") from None
        if not (math.isfinite(row[0]) and row[0] > 0):
            raise ValueError(f"{owner}: wavelength in {item!r} must be finite and > 0 nm")
        if not all(math.isfinite(v) and v >= 0 for v in row[1:]):
            raise ValueError(f"{owner}: {', '.join(fields)} in {item!r} must be finite and >= 0")
        rows.append(row)
    if len(rows) < 2:
        raise ValueError(f"{owner}: the table needs at least two '{form}' entries, got {text!r}")
    table = np.array(sorted(rows))
    if np.any(np.diff(table[:, 0]) <= 0):
        raise ValueError(f"{owner}: the table repeats a wavelength")
    return table[:, 0], list(table[:, 1:].T)


def _override_emission(settings, owner):
    """The emission spectrum set by ``Material.etendue`` (None for NODES)."""
    mode = getattr(settings, "emission_spectrum", "NODES")
    if mode == "NODES":
        return None

    def number(name, positive=False):
        value = float(getattr(settings, name))
        if not math.isfinite(value) or value < 0 or (positive and value == 0):
            raise ValueError(f"{owner}: emission {name} must be finite and {'> 0' if positive else '>= 0'}, "
                             f"got {value!r}")
        return value

    if mode == "FLAT":
        return ConstantSpectrum(number("radiance"))
    if mode == "BLACKBODY":
        return BlackbodySpectrum(number("temperature", positive=True), number("scale"))
    if mode == "TABULATED":
        wavelengths, values = parse_table(settings.table, owner)
        return TabulatedSpectrum(wavelengths, values, outside="zero")
    raise ValueError(f"{owner}: unknown emission spectrum mode {mode!r}")


def _override_surface(settings, notes):
    """The BSDF set by ``Material.etendue.surface`` (None for NODES)."""
    mode = getattr(settings, "surface", "NODES")
    if mode == "NODES":
        return None
    alpha = roughness_alpha(settings.roughness)
    if mode == "LIBRARY_METAL":
        return Conductor(*optical_data.metal(settings.library_metal), alpha=alpha)
    if mode == "LIBRARY_GLASS":
        return Dielectric(optical_data.glass(settings.library_glass), alpha=alpha)
    return _tabulated_conductor(settings.index_table, alpha, notes.owner)


def _tabulated_conductor(text, alpha, owner):
    """Conductor of an 'nm:n:k' table, refusing wavelengths outside it."""
    source = f"{owner}: n, k table"
    wavelengths, (n, k) = parse_rows(text, ("n", "k"), source)
    if np.any(n <= 0):
        raise ValueError(f"{source}: n must be > 0")
    return Conductor(BoundedTable(wavelengths, n, source), BoundedTable(wavelengths, k, source), alpha=alpha)


def _node_surface(material, node, notes, volume):
    """The :class:`_Surface` of the shader ``node`` linked to a material's Surface (its diffuse colour if
    it does not use nodes); none linked is black, or a transparent boundary if ``volume`` is linked."""
    if not _nodes_in_use(material):
        return _one(Lambertian(reflectance(material.diffuse_color)))
    if node is None:
        if not volume:
            notes("nothing is linked to the material output's Surface: black")
        return _Surface()
    return _convert_shader(node, notes)


def convert_material(material, warn, metres_per_unit=1.0):
    """Engine :class:`Material` of a Blender material (None: Blender's default grey).

    Its Volume output becomes the ``interior`` medium (coefficients per BU / ``metres_per_unit``): with
    nothing on Surface an index-matched boundary, inside a BSDF otherwise; a linked Surface without a
    BSDF is opaque (black or emitting) and its volume is not traced.
    """
    if material is None:
        return Material(bsdf=Lambertian(DEFAULT_GREY))
    notes = _Notes(f"material '{material.name}'", warn)
    node = _linked_to_output(material, "ShaderNodeOutputMaterial", "Volume")
    interior = None if node is None else _medium(_convert_volume(node, notes), 1.0 / metres_per_unit, notes)
    return _surface_around(material, interior, notes)


def _surface_around(material, interior, notes):
    """The engine :class:`Material` of a material's Surface (and Étendue overrides) bounding ``interior``
    (a Medium or None; dropped, with a note, inside an opaque surface); flushes ``notes``."""
    settings = _settings(material)
    emission = _override_emission(settings, notes.owner)
    bsdf = _override_surface(settings, notes)
    surface_node = _linked_to_output(material, "ShaderNodeOutputMaterial", "Surface")
    surface = _node_surface(material, surface_node, notes, interior is not None)
    emission = _emitted(surface.emission) if emission is None else emission
    bsdf = surface.bsdf() if bsdf is None else bsdf
    if interior is not None and bsdf is None and (surface_node is not None or emission is not None):
        notes("its surface has no BSDF (opaque, as in Cycles): the volume inside is not traced")
        interior = None
    notes.flush()
    return Material(emission=emission, bsdf=bsdf, two_sided=True, interior=interior)


def convert_world_medium(world, warn, metres_per_unit=1.0):
    """The world :class:`Medium` of a world's Volume output (None if nothing is linked to it)."""
    node = None if world is None else _linked_to_output(world, "ShaderNodeOutputWorld", "Volume")
    if node is None:
        return None
    notes = _Notes(f"world '{world.name}'", warn)
    medium = _medium(_convert_volume(node, notes), 1.0 / metres_per_unit, notes, bounded=False)
    notes.flush()
    return medium


def convert_volume_object(obj, matrix_world, metres_per_unit, name, warn):
    """The box primitive holding the medium of a file-backed Volume object instance, or None.

    The medium is its material's Volume output reading the object's grids (:mod:`.volumes`), its
    coefficients per BU times Cycles' object-space density factor, divided by ``metres_per_unit``. The
    box is the union of the voxel boxes of the grids it reads: Cycles bounds a volume object by the
    grids its shader reads, and renders nothing when it reads none. The material's Surface applies to
    the box as to a mesh (Cycles shades its generated bounding mesh with it).
    """
    owner = f"volume '{name}'"
    material = _slot_material(obj, 0)
    node = None if material is None else _linked_to_output(material, "ShaderNodeOutputMaterial", "Volume")
    if node is None:
        warn(f"{owner}: no material with a Volume shader: skipped")
        return None
    fields = volumes.FileGrids.of(obj, to_metres(matrix_world, metres_per_unit), owner, warn)
    if fields is None:
        return None
    notes = _Notes(f"material '{material.name}' of {owner}", warn)
    volume = _convert_volume(node, notes, fields)
    box = fields.box()
    if box is None:
        notes("its volume shader reads no grid of the volume (Cycles then renders nothing): skipped")
        notes.flush()
        return None
    medium = _medium(volume, volumes.density_scale(obj.data, matrix_world) / metres_per_unit, notes)
    lower, upper = box
    return Primitive(TriangleMesh.box(upper - lower), _surface_around(material, medium, notes),
                     translate_to(*(0.5 * (lower + upper))), None, name)


def convert_world(world, warn):
    """Uniform background spectral radiance of a world (None if it has none or it is black)."""
    if world is None:
        return None
    notes = _Notes(f"world '{world.name}'", warn)
    if not _nodes_in_use(world):
        return _emitted(np.array(tuple(world.color)[:3]))
    node = _linked_to_output(world, "ShaderNodeOutputWorld", "Surface")
    if node is None:
        return None
    if node.bl_idname != "ShaderNodeBackground":
        notes(f"node '{node.name}' ({node.bl_idname}) is not a Background: no background")
        return None
    inputs = _Inputs(node, notes)
    notes.flush()
    return _emitted(np.asarray(inputs.colour("Color", (0.05, 0.05, 0.05))) * inputs.strength("Strength"))


# ----------------------------------------------------------------------------------------------------
# Lights


def _light_colour(light):
    colour = np.array(tuple(light.color)[:3], dtype=np.float64)
    if getattr(light, "use_temperature", False):
        if hasattr(light, "temperature_color"):
            colour = colour * np.array(tuple(light.temperature_color)[:3])
        else:
            colour = colour * blackbody_rgb(light.temperature)
    return colour


def convert_light(obj, matrix_world, metres_per_unit, name, warn):
    """Engine lights / emitting primitives of a Blender light: (lights, primitives)."""
    light = obj.data
    kind = light.type
    colour = _light_colour(light)
    gain = 2.0 ** float(getattr(light, "exposure", 0.0))
    normalize = bool(getattr(light, "normalize", True))
    energy = float(light.energy) * gain
    owner = f"light '{name}'"
    if energy <= 0 or max(colour) <= 0:
        return [], []
    transform = to_metres(matrix_world, metres_per_unit)
    visible = bool(getattr(obj, "visible_camera", True))
    if kind in ("POINT", "SPOT"):
        radius = float(light.shadow_soft_size) * metres_per_unit
        if radius > 0:
            # Sphere (or Cycles' soft-falloff disk) of radiance L; its intensity is pi r^2 L.
            radiance = energy / (4.0 * np.pi**2 * radius**2) if normalize else energy / np.pi
            intensity = np.pi * radius**2 * radiance
        else:
            intensity = energy / (4.0 * np.pi) if normalize else energy / np.pi
        if kind == "SPOT":
            if radius > 0:
                warn(f"{owner}: spot radius {light.shadow_soft_size:g} ignored (traced as a point spot)")
            spot = SpotProfile(0.5 * float(light.spot_size), float(light.spot_blend))
            return [PointLight(spectral(intensity, colour), transform, spot=spot)], []
        if radius > 0 and getattr(light, "use_soft_falloff", False):
            warn(f"{owner}: soft falloff approximated by a point light (turn Soft Falloff off for an "
                 "emitting sphere)")
        elif radius > 0:
            if not visible:
                warn(f"{owner}: the emitting sphere is visible to camera rays (Blender's light is not)")
            centre = translate_to(*transform.origin)  # the radius is in metres already: no scale
            primitive = Primitive(Sphere(radius), Material(emission=spectral(radiance, colour)), centre, True,
                                  name)
            return [], [primitive]
        return [PointLight(spectral(intensity, colour), transform)], []
    if kind == "SUN":
        irradiance = energy
        half = 0.5 * float(light.angle)
        limit = 0.5 * np.pi - 1e-6
        if half > limit:
            warn(f"{owner}: sun angle above 180 deg clamped")
            half = limit
        if not normalize and half > 0:
            irradiance *= np.pi * np.sin(half) ** 2
        direction = -transform.axis_z
        return [DistantLight(spectral(irradiance, colour), direction, half)], []
    if kind == "AREA":
        shape = light.shape
        size_x = float(light.size)
        size_y = float(light.size_y) if shape in ("RECTANGLE", "ELLIPSE") else size_x
        if size_x <= 0 or size_y <= 0:
            return [], []
        if float(getattr(light, "spread", np.pi)) < np.pi - 1e-6:
            warn(f"{owner}: area spread below 180 deg is not supported (traced as Lambertian)")
        columns = np.linalg.norm(transform.linear[:, :2], axis=0)
        area = size_x * size_y * columns[0] * columns[1]  # m^2: transform already holds scale_length
        if shape in ("DISK", "ELLIPSE"):
            area *= np.pi / 4.0
            local = Transform(np.diag([size_x, size_y, 1.0, 1.0])) if size_x != size_y else None
            surface = Disk(0.5) if local is not None else Disk(0.5 * size_x)
        else:
            local = None
            surface = Rectangle(size_x, size_y)
        if area <= 0:
            return [], []
        radiance = energy / (np.pi * area) if normalize else energy / np.pi
        if not visible:
            warn(f"{owner}: the emitting surface is visible to camera rays (Blender's light is not)")
        placed = transform @ _FLIP_Z if local is None else transform @ _FLIP_Z @ local
        return [], [Primitive(surface, Material(emission=spectral(radiance, colour)), placed, True, name)]
    warn(f"{owner}: light type {kind} is not supported: skipped")
    return [], []


# ----------------------------------------------------------------------------------------------------
# Geometry


def _read_mesh(obj):
    """(vertices (n, 3) float64 BU, triangles (m, 3) int, material indices (m,)) of an evaluated object."""
    mesh = obj.to_mesh()
    try:
        if mesh is None:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
        nv = len(mesh.vertices)
        if len(mesh.polygons) and not len(mesh.loop_triangles):
            mesh.calc_loop_triangles()
        nt = len(mesh.loop_triangles)
        co = np.empty(3 * nv, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        tris = np.empty(3 * nt, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", tris)
        slots = np.empty(nt, dtype=np.int32)
        mesh.loop_triangles.foreach_get("material_index", slots)
        return co.reshape(nv, 3).astype(np.float64), tris.reshape(nt, 3).astype(np.int64), slots
    finally:
        obj.to_mesh_clear()


def _build_geometry(obj, name, warn):
    """Shapes of one evaluated mesh datablock: a list of (material slot, shape, local Transform or None)."""
    vertices, triangles, slots = _read_mesh(obj)
    if len(triangles) == 0:
        return []  # no faces (points, edges, empty geometry): nothing to trace, silently
    broken = ~np.all(np.isfinite(vertices[np.unique(triangles)]), axis=1)
    if broken.any():
        warn(f"object '{name}': {int(broken.sum())} vertex(es) of its faces have NaN or infinite coordinates: "
             "skipped")
        return []
    settings = _settings(obj)
    shape = getattr(settings, "shape", "MESH") if settings is not None else "MESH"
    if shape != "MESH":
        used = vertices[np.unique(triangles)]
        lo, hi = used.min(axis=0), used.max(axis=0)
        centre, dims = 0.5 * (lo + hi), hi - lo
        place = translate_to(*centre)
        try:
            if shape == "SPHERE":
                surface = Sphere(0.5 * dims.max())
            elif shape == "DISK":
                surface = Disk(0.5 * max(dims[0], dims[1]))
            else:
                surface = Rectangle(dims[0], dims[1])
        except ValueError:
            warn(f"object '{name}': its bounding box is flat or empty, no {shape.lower()} fits: skipped")
            return []
        return [(int(slots[0]), surface, place)]
    parts = []
    degenerate = 0
    for slot in np.unique(slots):
        subset = triangles[slots == slot]
        used, inverse = np.unique(subset, return_inverse=True)
        try:
            parts.append((int(slot), TriangleMesh(vertices[used], inverse.reshape(-1, 3)), None))
        except DegenerateMeshError:
            degenerate += 1
    if not parts:
        warn(f"object '{name}': degenerate mesh (no triangle of non-zero area): skipped")
    elif degenerate:
        warn(f"object '{name}': {degenerate} material slot(s) hold only zero-area triangles: skipped")
    return parts


def _geometry_key(obj):
    """Evaluated geometry is shared by everything that instances the same evaluated datablock."""
    data = obj.data
    shape = getattr(_settings(obj), "shape", "MESH") if _settings(obj) is not None else "MESH"
    if obj.type == "MESH" and data is not None:
        return ("MESH", data.as_pointer(), shape)
    return (obj.type, obj.original.as_pointer(), data.as_pointer() if data is not None else 0, shape)


def _slot_material(obj, slot):
    slots = obj.material_slots
    return slots[slot].material if 0 <= slot < len(slots) else None


_TARGET = {"AUTO": None, "YES": True, "NO": False}


# ----------------------------------------------------------------------------------------------------
# Visibility of a VIEWPORT depsgraph's objects in renders


def _render_collections(scene):
    """Pointers of the collections of ``scene`` enabled for rendering (not under a hide_render one)."""
    enabled = set()

    def walk(collection):
        if collection.hide_render:
            return
        enabled.add(collection.as_pointer())
        for child in collection.children:
            walk(child)

    walk(scene.collection)
    return enabled


def _hidden_in_render(inst, enabled):
    obj = inst.object.original
    if obj.hide_render:
        return True
    if inst.is_instance:
        parent = inst.parent
        return parent is not None and parent.original.hide_render
    collections = list(obj.users_collection)
    return bool(collections) and not any(c.as_pointer() in enabled for c in collections)


# ----------------------------------------------------------------------------------------------------


def _placeable(matrix_world, name, warn):
    """Whether ``matrix_world`` places an object (an engine Transform accepts it); if not, a warning names
    the object and why (a zero scale on an axis, a NaN or infinite entry): it is skipped, the render
    goes on."""
    try:
        Transform(np.array(matrix_world, dtype=np.float64).reshape(4, 4))
    except ValueError as error:
        warn(f"object '{name}': {error}: skipped")
        return False
    return True


def translate(depsgraph, warnings=None):
    """Translate an evaluated depsgraph into a :class:`Translation` (module docstring).

    ``warnings``: a list to append the warnings to (also returned as ``Translation.warnings``).
    Raises ValueError for invalid Étendue settings (e.g. a bad emission table), naming the material.
    """
    warn = _Warnings(warnings)
    scene_eval = depsgraph.scene_eval
    original_scene = depsgraph.scene
    metres_per_unit = float(scene_eval.unit_settings.scale_length) or 1.0
    camera = original_scene.camera
    camera = camera.evaluated_get(depsgraph) if camera is not None else None
    viewport = depsgraph.mode != "RENDER"
    enabled = _render_collections(original_scene) if viewport else None

    scene = Scene(background=convert_world(scene_eval.world, warn),
                  medium=convert_world_medium(scene_eval.world, warn, metres_per_unit))
    observers = []
    geometry = {}
    materials = {}

    def material_of(mat):
        key = None if mat is None else mat.original.as_pointer()
        if key not in materials:
            materials[key] = convert_material(mat, warn, metres_per_unit)
        return materials[key]

    for inst in depsgraph.object_instances:
        obj = inst.object
        if viewport and _hidden_in_render(inst, enabled):
            continue
        name = obj.name if not inst.is_instance or inst.parent is None else f"{inst.parent.name}/{obj.name}"
        if _observer_kind(obj) != "NONE":
            observers.append(ObserverEntry(name, obj, inst.matrix_world.copy()))
            continue
        traced = obj.type == "LIGHT" or (obj.type in MESH_TYPES | {"VOLUME"} and inst.show_self)
        if traced and not _placeable(inst.matrix_world, name, warn):
            continue
        if obj.type == "LIGHT":
            lights, primitives = convert_light(obj, inst.matrix_world.copy(), metres_per_unit, name, warn)
            for light in lights:
                scene.add_light(light)
            for primitive in primitives:
                scene.add_primitive(primitive)
            continue
        if obj.type == "VOLUME" and inst.show_self:
            primitive = convert_volume_object(obj, inst.matrix_world.copy(), metres_per_unit, name, warn)
            if primitive is not None:
                scene.add_primitive(primitive)
            continue
        if obj.type not in MESH_TYPES or not inst.show_self:
            continue
        matrix = inst.matrix_world.copy()
        key = _geometry_key(obj)
        if key not in geometry:
            geometry[key] = _build_geometry(obj, name, warn)
        parts = geometry[key]
        if not parts:
            continue
        transform = to_metres(matrix, metres_per_unit)
        settings = _settings(obj)
        target = _TARGET.get(getattr(settings, "light_target", "AUTO") if settings is not None else "AUTO")
        for slot, surface, local in parts:
            placed = transform if local is None else transform @ local
            scene.add_primitive(Primitive(surface, material_of(_slot_material(obj, slot)), placed, target, name))

    return Translation(scene=scene, observers=observers, metres_per_unit=metres_per_unit, camera=camera,
                       warnings=warn.list)
