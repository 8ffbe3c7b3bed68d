"""The benchmark's room camera (g) built in Blender (PyPI ``bpy``) and rendered by its own Cycles.

Cycles on the CPU with 2 threads, adaptive sampling, denoising and both clamps off, every bounce limit
at 1024 (Russian roulette ends paths as in the other tools), a 1-pixel box filter, the ``Standard``
view transform; the render is saved as a float EXR and read back with Blender's OpenImageIO (the
Combined pass is scene-linear). Walls are cubes with a Diffuse BSDF of colour 0.5 (linear), the patch a
plane with an Emission shader of strength 1: Cycles' radiance 1 W/m^2/sr in every channel, the flat
1 W/m^2/sr/nm of the other tools per nm. A Cycles mesh emits from both faces: the patch's back lights
the 0.1 mm gap under the ceiling, whose light the patch (black to reflection) absorbs.
"""

import tempfile
import time
from pathlib import Path

import numpy as np

from . import scenes


def _bpy():
    import bpy

    return bpy


def _material(bpy, name, shader, colour, strength=None):
    material = bpy.data.materials.new(name)
    if material.node_tree is None:  # bpy 4.5 creates materials without nodes
        material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    node = nodes.new(shader)
    node.inputs["Color"].default_value = (colour, colour, colour, 1.0)
    if strength is not None:
        node.inputs["Strength"].default_value = strength
    out = nodes.new("ShaderNodeOutputMaterial")
    material.node_tree.links.new(node.outputs[0], out.inputs["Surface"])
    return material


def room_camera(spec: scenes.RoomScene, spp, threads=2):
    """Build (g) in a new empty Blender scene set up for ``spp`` Cycles samples; returns the scene."""
    bpy = _bpy()
    import mathutils

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    wall = _material(bpy, "Wall", "ShaderNodeBsdfDiffuse", spec.reflectance)
    for k, (lower, upper) in enumerate(spec.walls()):
        lower, upper = np.asarray(lower), np.asarray(upper)
        bpy.ops.mesh.primitive_cube_add(size=2.0, location=(0.5 * (lower + upper)).tolist())
        obj = bpy.context.object
        obj.name, obj.scale = f"Wall{k}", (0.5 * (upper - lower)).tolist()
        obj.data.materials.append(wall)
    bpy.ops.mesh.primitive_plane_add(size=spec.patch, location=(0.0, 0.0, spec.patch_height), rotation=(np.pi, 0, 0))
    patch = bpy.context.object
    patch.data.materials.append(_material(bpy, "Patch", "ShaderNodeEmission", 1.0, strength=spec.radiance))
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    forward, up, right = spec.camera_frame()
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, -forward, spec.camera_position
    camera.matrix_world = mathutils.Matrix(m.tolist())  # rows
    camera.data.sensor_fit = "AUTO"
    camera.data.angle = np.radians(spec.camera_fov_deg)
    scene.camera = camera
    world = bpy.data.worlds.new("World")
    scene.world = world
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = spec.camera_pixels
    scene.render.resolution_percentage = 100
    scene.render.threads_mode, scene.render.threads = "FIXED", int(threads)
    scene.view_settings.view_transform = "Standard"
    c = scene.cycles
    c.device, c.samples, c.use_adaptive_sampling, c.use_denoising = "CPU", int(spp), False, False
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = 1024
    c.transparent_max_bounces = c.volume_bounces = 1024
    c.pixel_filter_type, c.filter_width = "BOX", 1.0
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    return scene


def render(scene, seed):
    """One timed Cycles render -> (image (ny, nx) of radiance, the mean of R, G, B; seconds).

    The time is that of ``bpy.ops.render.render`` (scene sync and BVH build included, as Étendue's
    includes compiling its scene); writing and reading the EXR are not timed."""
    bpy = _bpy()
    scene.cycles.seed = int(seed)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "cycles.exr"
        scene.render.filepath = str(path)
        start = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        seconds = time.perf_counter() - start
        if not path.is_file():  # render() returns FINISHED even when it failed: check the output
            raise RuntimeError("Cycles wrote no image")
        bpy.utils.expose_bundled_modules()
        import OpenImageIO

        pixels = OpenImageIO.ImageInput.open(str(path))
        image = np.asarray(pixels.read_image("float"), dtype=np.float64)
        pixels.close()
    return image[..., :3].mean(axis=2), seconds
