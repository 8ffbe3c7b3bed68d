"""Rendering one tiny scene with Étendue's render engine and with the bpy module's own Cycles, and
comparing the two per image region within noise (the parity tests' shared helpers).

A scene is a ``build(scene)`` function that adds objects, lights, materials and the camera to an empty
factory scene. Each engine renders it twice (seeds 1 and 2) at :data:`SIZE` pixels: Cycles on the CPU
with clamping, denoising, adaptive sampling and glossy filtering off, a 1-pixel box filter and
:data:`BOUNCES` bounces of every kind; Étendue with its defaults (Russian roulette, no depth limit
before 1000). The image is cut into :data:`REGIONS` regions of 8 x 8 pixels; an engine's region mean is
the mean of its two renders, its standard error sqrt(sum over pixels (a - b)^2 / 4) / n from the
pixel-by-pixel difference of the two seeds (n = 64 pixels: 64 degrees of freedom per region), and
two engines differ by z = (E - C) / sqrt(sigma_E^2 + sigma_C^2) standard errors.
"""

from dataclasses import dataclass

import bpy
import numpy as np

SIZE = (32, 24)
REGIONS = (3, 4)  # rows, columns of 8 x 8 pixels
BOUNCES = 64


def new_material(name):
    """A new material using nodes, its node tree emptied but for the Material Output: (material, nodes)."""
    material = bpy.data.materials.new(name)
    if material.node_tree is None:  # bpy 4.5 creates materials without nodes; 5.x always has them
        material.use_nodes = True
    nodes = material.node_tree.nodes
    for node in [n for n in nodes if n.type != "OUTPUT_MATERIAL"]:
        nodes.remove(node)
    return material, nodes


def shader_node(nodes, kind, properties=None, **inputs):
    """A new node of ``kind`` (e.g. "ShaderNodeBsdfGlass") in ``nodes``, with node ``properties`` (e.g.
    {"distribution": "GGX"}) and ``inputs`` (input names with underscores for spaces) set."""
    node = nodes.new(kind)
    for key, value in (properties or {}).items():
        setattr(node, key, value)
    for key, value in inputs.items():
        node.inputs[key.replace("_", " ")].default_value = value
    return node


def shader_material(kind, properties=None, socket="Surface", **inputs):
    """A material whose ``socket`` (Surface or Volume) is a :func:`shader_node` of ``kind``."""
    material, nodes = new_material(kind)
    node = shader_node(nodes, kind, properties, **inputs)
    output = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    material.node_tree.links.new(node.outputs[0], output.inputs[socket])
    return material


def add_plane(material, size=4.0, location=(0.0, 0.0, 0.0)):
    bpy.ops.mesh.primitive_plane_add(size=size, location=location)
    if material is not None:
        bpy.context.object.data.materials.append(material)
    return bpy.context.object


def add_sphere(material, radius=0.5, location=(0.0, 0.0, 0.5)):
    """A flat-shaded UV sphere (32 x 16; Étendue traces flat faces: no smooth shading normals)."""
    bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=location, segments=32, ring_count=16)
    bpy.ops.object.shade_flat()
    if material is not None:
        bpy.context.object.data.materials.append(material)
    return bpy.context.object


def add_light(kind, location, rotation=(0.0, 0.0, 0.0), **settings):
    """A light of ``kind`` (POINT, SPOT, SUN, AREA) with ``settings`` (Light attributes) set."""
    bpy.ops.object.light_add(type=kind, location=location, rotation=rotation)
    light = bpy.context.object.data
    for key, value in settings.items():
        setattr(light, key, value)
    return bpy.context.object


def add_camera(location=(0.0, -3.2, 1.6), tilt_deg=65.0):
    """The scene camera at ``location``, tilted ``tilt_deg`` from looking straight down, towards +Y."""
    bpy.ops.object.camera_add(location=location, rotation=(np.radians(tilt_deg), 0.0, 0.0))
    bpy.context.scene.camera = bpy.context.object


AREA_LIGHT = ("AREA", (0.8, -0.6, 2.0), (0.0, 0.0, 0.0), {"energy": 200.0, "size": 1.0})
"""The common scenes' light: a 1 m square area light of 200 W, 2 m above the floor, out of the camera's view."""


def floor_and_sphere(material, floor=None, light=AREA_LIGHT):
    """The common scene: a 4 m plane of the material ``floor()`` (default: that of ``material()``) and a
    sphere of ``material()`` under ``light`` ((kind, location, rotation, settings) of :func:`add_light`;
    None: no light), the camera looking down at 25 degrees (no light is in its view)."""
    def build(scene):
        shared = material()
        add_plane(shared if floor is None else floor())
        add_sphere(shared)
        if light is not None:
            kind, location, rotation, settings = light
            add_light(kind, location, rotation, **settings)
        add_camera()
    return build


def _settings(scene, engine, seed, cycles_samples, etendue_samples):
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.render.engine = engine
    if engine == "CYCLES":
        cycles = scene.cycles
        cycles.device, cycles.samples, cycles.seed = "CPU", cycles_samples, seed
        cycles.use_denoising = cycles.use_adaptive_sampling = False
        cycles.sample_clamp_direct = cycles.sample_clamp_indirect = 0.0
        cycles.blur_glossy = 0.0
        cycles.pixel_filter_type, cycles.filter_width = "BOX", 1.0
        for bounces in ("max_bounces", "diffuse_bounces", "glossy_bounces", "transmission_bounces",
                        "volume_bounces", "transparent_max_bounces"):
            setattr(cycles, bounces, BOUNCES)
    else:
        scene.etendue.samples, scene.etendue.seed = etendue_samples, seed


def render(build, engine, seed, path, cycles_samples=256, etendue_samples=128):
    """The Combined pass (rows from the top, columns, RGB; float64) of one render of ``build``'s scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    build(scene)
    _settings(scene, engine, seed, cycles_samples, etendue_samples)
    bpy.ops.render.render()
    image_settings = scene.render.image_settings
    if hasattr(image_settings, "media_type"):  # Blender 5.x
        image_settings.media_type = "IMAGE"
    image_settings.file_format, image_settings.color_depth = "OPEN_EXR", "32"
    bpy.data.images["Render Result"].save_render(str(path))
    bpy.utils.expose_bundled_modules()
    import OpenImageIO as oiio

    reader = oiio.ImageInput.open(str(path))
    pixels = np.asarray(reader.read_image(0, 0, 0, reader.spec().nchannels, "float"), dtype=np.float64)
    reader.close()
    return pixels[..., :3]


def regions(build, engine, tmp_path, **samples):
    """Region means (rows, columns, 3) of the two seeds' mean image, and their standard errors."""
    a, b = (render(build, engine, seed, tmp_path / f"{engine}-{seed}.exr", **samples) for seed in (1, 2))
    rows, columns = REGIONS
    shape = (rows, SIZE[1] // rows, columns, SIZE[0] // columns, 3)
    n = shape[1] * shape[3]
    mean = (0.5 * (a + b)).reshape(shape).mean(axis=(1, 3))
    error = np.sqrt(((a - b).reshape(shape) ** 2).sum(axis=(1, 3)) / 4.0) / n
    return mean, error


@dataclass
class Comparison:
    """Region means and standard errors of Cycles and Étendue (rows, columns, RGB)."""

    cycles: np.ndarray
    cycles_error: np.ndarray
    etendue: np.ndarray
    etendue_error: np.ndarray

    @property
    def sigma(self):
        return np.sqrt(self.cycles_error**2 + self.etendue_error**2)

    @property
    def z(self):
        """(E - C) / sigma per region and channel; 0 where both engines render exactly 0 (no noise, no light)."""
        difference = self.etendue - self.cycles
        unresolved = self.sigma == 0
        assert np.all(difference[unresolved] == 0), "a region without noise differs"
        return np.divide(difference, self.sigma, out=np.zeros_like(difference), where=~unresolved)

    @property
    def ratio(self):
        """Étendue / Cycles per region and channel (1 where both are 0)."""
        return np.divide(self.etendue, self.cycles, out=np.ones_like(self.cycles), where=self.cycles != 0)

    @property
    def ratio_error(self):
        """The standard error of :attr:`ratio` (first order: the two engines' relative errors in quadrature)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = np.hypot(self.etendue_error / self.etendue, self.cycles_error / self.cycles)
        return np.where(self.cycles != 0, self.ratio * np.nan_to_num(relative), 0.0)

    @property
    def image_ratio(self):
        """Whole-image mean ratio per channel, Étendue / Cycles."""
        return self.etendue.mean(axis=(0, 1)) / self.cycles.mean(axis=(0, 1))

    @property
    def image_ratio_error(self):
        """The standard error of :attr:`image_ratio` (the regions' errors are independent)."""
        def relative(mean, error):
            return np.sqrt((error**2).sum(axis=(0, 1))) / mean.sum(axis=(0, 1))
        return self.image_ratio * np.hypot(relative(self.etendue, self.etendue_error),
                                           relative(self.cycles, self.cycles_error))

    def report(self):
        return f"regions (E / C):\n{self.ratio.round(4)}\nz:\n{self.z.round(1)}"

    def assert_resolved(self, relative=0.02):
        """The comparison resolves differences of a few per cent: median relative error below ``relative``."""
        lit = self.cycles > 0
        assert lit.any() and np.median(self.sigma[lit] / self.cycles[lit]) < relative, \
            f"the comparison must be resolved: median sigma / C {np.median(self.sigma[lit] / self.cycles[lit]):.3g}"

    def assert_agree(self, within=4.0):
        """An exact mapping: every region and channel within ``within`` combined standard errors."""
        self.assert_resolved()
        assert np.all(np.abs(self.z) < within), self.report()


def compare(build, tmp_path, **samples):
    """The :class:`Comparison` of ``build``'s scene rendered by both engines, two seeds each."""
    cycles, cycles_error = regions(build, "CYCLES", tmp_path, **samples)
    etendue, etendue_error = regions(build, "ETENDUE", tmp_path, **samples)
    return Comparison(cycles, cycles_error, etendue, etendue_error)
