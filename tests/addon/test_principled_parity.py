"""Parity of the Principled BSDF with Cycles itself (bpy's own Cycles on the CPU).

The same tiny scene (32 x 24 pixels: a 4 m plane, a flat-shaded sphere, an area light, a camera looking
down at 25 degrees) is rendered by Cycles (256 samples per pixel; clamping, denoising, adaptive
sampling and glossy filtering off; 1-pixel box filter) and by Étendue (128 samples per pixel), each
with seeds 1 and 2. The image is cut into 4 x 3 regions of 8 x 8 pixels; each engine's region mean is
the mean of its two renders, its standard error sqrt(sum over pixels (a - b)^2 / 4) / 64 from the
pixel-by-pixel difference of the two seeds (64 degrees of freedom per region). Étendue's Principled is
an exact mapping of Cycles' (up to its albedo tables, computed here by quadrature where Cycles reads
16^3 and 32^2 tables, and the fit Cycles uses for a dielectric's average Fresnel), so every region of
every channel must agree within 4 combined standard errors. Measured (bpy 5.3, a 48 x 24 sphere): the
default material's regions within 2.2 sigma (ratios 0.988-1.013); with the old mapping (Lambert base,
no specular layer) they were up to 11 % too bright. The flat-shaded sphere: Étendue has no smooth shading normals.
"""

import bpy
import numpy as np
import pytest

SIZE = (32, 24)
REGIONS = (3, 4)  # rows, columns of 8 x 8 pixels


def _scene(engine, seed, settings, sphere):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    material = bpy.data.materials.new("Default")
    if material.node_tree is None:  # bpy 4.5 creates materials without nodes
        material.use_nodes = True
    principled = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    for name, value in settings.items():
        principled.inputs[name].default_value = value
    bpy.ops.mesh.primitive_plane_add(size=4.0, location=(0.0, 0.0, 0.0))
    bpy.context.object.data.materials.append(material)
    if sphere:
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(0.0, 0.0, 0.5), segments=32, ring_count=16)
        bpy.ops.object.shade_flat()
        bpy.context.object.data.materials.append(material)
    bpy.ops.object.light_add(type="AREA", location=(0.8, -0.6, 2.0))
    bpy.context.object.data.energy, bpy.context.object.data.size = 200.0, 1.0
    bpy.ops.object.camera_add(location=(0.0, -3.2, 1.6), rotation=(np.radians(65.0), 0.0, 0.0))
    scene.camera = bpy.context.object
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.render.engine = engine
    if engine == "CYCLES":
        cycles = scene.cycles
        cycles.device, cycles.samples, cycles.seed = "CPU", 256, seed
        cycles.use_denoising = cycles.use_adaptive_sampling = False
        cycles.sample_clamp_direct = cycles.sample_clamp_indirect = 0.0
        cycles.blur_glossy, cycles.max_bounces = 0.0, 8
        cycles.pixel_filter_type, cycles.filter_width = "BOX", 1.0
    else:
        scene.etendue.samples, scene.etendue.seed = 128, seed
    return scene


def _render(engine, seed, settings, sphere, path):
    """The Combined pass (rows from the top, columns, RGB) of one render."""
    scene = _scene(engine, seed, settings, sphere)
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


def _regions(engine, settings, sphere, tmp_path):
    """Region means (rows, columns, 3) of the two seeds' mean and their standard errors."""
    a, b = (_render(engine, seed, settings, sphere, tmp_path / f"{engine}-{seed}.exr") for seed in (1, 2))
    rows, columns = REGIONS
    shape = (rows, SIZE[1] // rows, columns, SIZE[0] // columns, 3)
    n = shape[1] * shape[3]
    mean = (0.5 * (a + b)).reshape(shape).mean(axis=(1, 3))
    error = np.sqrt(((a - b).reshape(shape) ** 2).sum(axis=(1, 3)) / 4.0) / n
    return mean, error


@pytest.mark.parametrize("settings, sphere", [
    ({}, True),  # Blender's default material: base 0.8, roughness 0.5, IOR 1.5, Specular IOR Level 0.5
    ({"Metallic": 0.6, "Roughness": 0.35, "Base Color": (0.7, 0.7, 0.7, 1.0), "Specular Tint": (0.6, 0.6, 0.6, 1.0),
      "Coat Weight": 0.8, "Coat Roughness": 0.15, "Coat Tint": (0.85, 0.85, 0.85, 1.0), "IOR": 1.6}, True),
], ids=["default", "coated grey metal"])
def test_principled_regions_agree_with_cycles(blank, settings, sphere, tmp_path):
    """Every region and channel within 4 sigma, for grey colours (constant spectra: Étendue's spectral
    arithmetic is then Cycles' RGB arithmetic; colours: test_coloured_tints_differ_as_products_of_spectra)."""
    cycles, cycles_error = _regions("CYCLES", settings, sphere, tmp_path)
    etendue, etendue_error = _regions("ETENDUE", settings, sphere, tmp_path)
    sigma = np.sqrt(cycles_error**2 + etendue_error**2)
    assert np.all(cycles > 0) and np.median(sigma / cycles) < 0.02, "the comparison must be resolved"
    z = (etendue - cycles) / sigma
    assert np.all(np.abs(z) < 4.0), f"regions (E / C):\n{(etendue / cycles).round(4)}\nz:\n{z.round(1)}"


def test_coloured_tints_differ_as_products_of_spectra(blank, tmp_path):
    """Colours: Cycles multiplies RGB triples where Étendue multiplies spectra (the add-on's RGB ->
    spectrum), and the RGB of a product of spectra is not the product of their RGBs (base (0.9, 0.5,
    0.2) times a coat tint (0.8, 0.9, 1.0): 1.030, 0.993, 1.027 times the RGB product). So a colour seen
    in a colour differs: interreflections of that base between sphere and plane up to 12 % in blue, and
    the non-linear energy compensation of a coloured metal alone 0.6 % in blue (measured, bpy 5.3). The
    documented size asserted here, the whole-image ratio per channel of a coloured metal under a
    coloured coat with a coloured Specular Tint (plane alone, one bounce): 1.022, 1.002, 1.052
    (+- 0.01), every region within 6 %."""
    settings = {"Metallic": 0.6, "Roughness": 0.35, "Base Color": (0.9, 0.5, 0.2, 1.0),
                "Specular Tint": (1.0, 0.7, 0.5, 1.0), "Coat Weight": 0.8, "Coat Roughness": 0.15,
                "Coat Tint": (0.8, 0.9, 1.0, 1.0)}
    cycles, _ = _regions("CYCLES", settings, False, tmp_path)
    etendue, _ = _regions("ETENDUE", settings, False, tmp_path)
    ratio = etendue.mean(axis=(0, 1)) / cycles.mean(axis=(0, 1))
    assert np.all(np.abs(ratio - (1.022, 1.002, 1.052)) < 0.01), ratio
    assert np.all(np.abs(etendue / cycles - 1.0) < 0.06), (etendue / cycles).round(3)
