"""One bad object, value or angle does not sink a render: it is skipped or corrected with a warning that
names it and says why (addon/translate/, addon/observers.py, addon/outline.py).

The readings here are checked against the closed form of a fibre above a flat emitting sphere (the one
of tests/test_cli.py's frame test): a sphere of radius r_s = 0.1 m and spectral radiance L = 1 /nm
(FLAT), seen on axis from h = 2 m by a fibre of radius R = 1 mm whose acceptance holds the whole sphere,
reads P = pi r_s^2 L 400 nm 2 pi (1 - h / sqrt(h^2 + R^2)) by reciprocity (the sphere's projected area
times the solid angle of the fibre's face seen from it; exact up to O(R^2 / h^2) terms of the sphere's
curvature, far below the 4 sigma tolerance).
"""

import json
import math

import bpy
import numpy as np
import pytest

from etendue.addon import measure as measuring
from etendue.addon import translate as tr
from etendue.addon.translate import units
from etendue.addon.observers import engine_observer, observer_rotation
from etendue.addon.outline import world_outline
from test_translate import volume_material  # pytest puts a test's folder (no __init__.py) on sys.path

H, SPHERE_RADIUS, FIBRE_RADIUS = 2.0, 0.1, 1e-3


def expected_power():
    return math.pi * SPHERE_RADIUS**2 * 400.0 * 2 * math.pi * (1 - H / math.sqrt(H * H + FIBRE_RADIUS**2))


def lamp(name="Lamp", location=(0.0, 0.0, 0.0)):
    """A flat-emitting sphere (Étendue's exact sphere, L = 1 W/m^2/sr/nm)."""
    bpy.ops.mesh.primitive_uv_sphere_add(radius=SPHERE_RADIUS, location=location)
    sphere = bpy.context.object
    sphere.name = name
    sphere.etendue.shape = "SPHERE"
    material = bpy.data.materials.new(f"{name} material")
    material.etendue.emission_spectrum = "FLAT"
    material.etendue.radiance = 1.0
    sphere.data.materials.append(material)
    return sphere


def fibre(name="Fibre", location=(0.0, 0.0, H), acceptance=math.radians(5.0), samples=40_000):
    obj = bpy.data.objects.new(name, None)
    bpy.context.collection.objects.link(obj)
    obj.location = location
    settings = obj.etendue.observer
    settings.kind, settings.radius, settings.acceptance_angle = "FIBRE", FIBRE_RADIUS, acceptance
    settings.sampling, settings.samples, settings.bins = "TARGETED", samples, 1
    return obj


def within(record, expected, k=4.0):
    return abs(record["power_W"] - expected) < k * record["power_error_W"]


def depsgraph():
    return bpy.context.evaluated_depsgraph_get()


@pytest.mark.parametrize("fault", ["zero scale", "NaN location"])
def test_a_degenerate_object_is_skipped_by_name_and_the_render_goes_on(blank, fault):
    """A second emitter scaled by 0 on one axis (a singular matrix), or placed at NaN: skipped with a
    warning naming it and saying why; the fibre still reads the good lamp's closed form."""
    lamp()
    bad = lamp("Broken", location=(0.0, 0.0, -5.0))
    if fault == "zero scale":
        bad.scale = (1.0, 1.0, 0.0)
    else:
        bad.location = (float("nan"), 0.0, 0.0)
    fibre()
    translation = tr.translate(depsgraph())
    assert [p.name for p in translation.scene.primitives] == ["Lamp"]
    why = "singular" if fault == "zero scale" else "finite"
    assert [w for w in translation.warnings if "'Broken'" in w and why in w and w.endswith("skipped")]
    [result] = measuring.measure(depsgraph())
    assert result.error is None and within(result.record, expected_power())


def test_a_nan_vertex_skips_its_mesh_naming_the_cause(blank):
    """A mesh with one NaN vertex: skipped with a warning naming it and NaN (not "no triangle of
    non-zero area"); the other mesh of the scene is traced."""
    lamp()
    mesh = bpy.data.meshes.new("Torn")
    mesh.from_pydata([(0.0, 0.0, -1.0), (1.0, 0.0, -1.0), (0.0, float("nan"), -1.0)], [], [(0, 1, 2)])
    bpy.context.collection.objects.link(bpy.data.objects.new("Torn", mesh))
    translation = tr.translate(depsgraph())
    assert [p.name for p in translation.scene.primitives] == ["Lamp"]
    [warning] = [w for w in translation.warnings if "'Torn'" in w]
    assert "NaN" in warning and "1 vertex" in warning and "zero area" not in warning


def test_a_negative_emission_strength_is_named_not_only_no_emitter(blank, emission_material):
    """The only emitter has Strength -1: the observer fails with "no emitter", and the warnings that
    come with it name the material and the negative strength."""
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    material = emission_material(-1.0)
    material.name = "Backwards"
    bpy.context.object.data.materials.append(material)
    fibre()
    [result] = measuring.measure(depsgraph())
    assert "no emitter" in result.error
    assert any("material 'Backwards'" in w and "Strength -1 is negative" in w for w in result.warnings)


def test_a_nan_colour_channel_is_named_and_the_others_kept(blank, emission_material):
    """Emission colour (NaN, 1, 1) x 5: a warning names the material and the input; the emitted radiance
    is that of colour (0, 1, 1) x 5 (the finite channels kept)."""
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    material = emission_material(5.0, (float("nan"), 1.0, 1.0))
    material.name = "Odd"
    bpy.context.object.data.materials.append(material)
    translation = tr.translate(depsgraph())
    assert any("material 'Odd'" in w and "input 'Color'" in w and "nan" in w for w in translation.warnings)
    emitted = translation.scene.primitives[0].material.emission
    reference = units.spectral(1.0, np.array([0.0, 5.0, 5.0]))
    wavelengths = np.linspace(400.0, 760.0, 7)
    np.testing.assert_allclose(emitted(wavelengths), reference(wavelengths), rtol=1e-12)
    assert reference(wavelengths).max() > 0


def test_a_nan_voxel_is_named(blank, tmp_path):
    """A .vdb density grid with a NaN voxel: a warning names the volume, the grid and the count."""
    from etendue.addon.translate import vdb as volume_files

    vdb = volume_files.bundled_openvdb()
    grid = vdb.FloatGrid()
    grid.name = "density"
    grid.copyFromArray(np.ones((2, 2, 2), dtype=np.float32), ijk=(0, 0, 0))
    grid.getAccessor().setValueOn((1, 0, 1), float("nan"))  # copyFromArray would leave a NaN inactive
    vdb.write(str(tmp_path / "fog.vdb"), grids=[grid])
    material, _ = volume_material("Fog", "ShaderNodeVolumePrincipled")
    data = bpy.data.volumes.new("Fog")
    data.filepath = str(tmp_path / "fog.vdb")
    data.materials.append(material)
    bpy.context.collection.objects.link(bpy.data.objects.new("Fog", data))
    warnings = tr.translate(depsgraph()).warnings
    assert any("volume 'Fog'" in w and "grid 'density'" in w and "1 NaN" in w for w in warnings), warnings


def test_a_fibre_acceptance_of_90_degrees_is_accepted(blank):
    """90 degrees, the property's maximum, is stored as float32 1.5707963705062866 > pi/2: the engine
    fibre gets pi/2 exactly; an angle just below is passed unchanged (bit for bit)."""
    obj = fibre(acceptance=math.radians(90.0))
    settings = obj.etendue.observer
    assert settings.acceptance_angle > math.pi / 2
    assert engine_observer(settings, obj.matrix_world, 1.0).acceptance == math.pi / 2
    settings.acceptance_angle = math.radians(89.0)
    assert engine_observer(settings, obj.matrix_world, 1.0).acceptance == settings.acceptance_angle
    settings.acceptance_angle = math.radians(90.0)
    lamp()
    [result] = measuring.measure(depsgraph())
    assert result.error is None and result.record["status"] == "complete"


def test_outline_and_measurement_look_the_same_way_under_a_squashed_parent(blank):
    """A fibre turned 45 degrees about X under a parent scaled (1, 1, 0.2): the direction the user sees
    its -Z arrow point, d = normalise(M (0, 0, -1)), is where the measurement looks and where the
    outline's cone opens (to 1e-12); the polar decomposition's rotation would look 33.7 degrees away.
    A lamp 2 m along d (acceptance 5 degrees) then reads the closed form."""
    parent = bpy.data.objects.new("Squash", None)
    bpy.context.collection.objects.link(parent)
    parent.scale = (1.0, 1.0, 0.2)
    obj = fibre(location=(0.0, 0.0, 0.0))
    obj.parent = parent
    obj.rotation_euler = (math.radians(45.0), 0.0, 0.0)
    bpy.context.view_layer.update()
    m = np.array(obj.matrix_world)
    d = m[:3, :3] @ (0.0, 0.0, -1.0)
    d /= np.linalg.norm(d)
    u, _, vt = np.linalg.svd(m[:3, :3])
    polar = -(u @ vt)[:, 2]
    assert math.degrees(math.acos(polar @ d)) == pytest.approx(33.7, abs=0.05)

    observer = engine_observer(obj.etendue.observer, obj.matrix_world, 1.0)
    np.testing.assert_allclose(observer.axis, d, atol=1e-12)
    segments = world_outline(obj.etendue.observer, obj.matrix_world)
    generators = segments[-4:]  # apex -> rim: four generators of the acceptance cone
    cone_axis = generators[:, 1].mean(axis=0) - generators[:, 0].mean(axis=0)
    np.testing.assert_allclose(cone_axis / np.linalg.norm(cone_axis), d, atol=1e-12)
    rotation = observer_rotation(obj.matrix_world)
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)

    lamp(location=tuple(m[:3, 3] + H * d))
    [result] = measuring.measure(depsgraph())
    assert within(result.record, expected_power())
    assert json.loads(obj.etendue.observer.reading)["status"] == "complete"
