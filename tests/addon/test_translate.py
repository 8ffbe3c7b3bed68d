"""Blender scene -> engine scene translation (addon/translate/), checked against closed forms.

Scenes are built with bpy from an empty factory scene and translated from the VIEWPORT depsgraph
(``evaluated_depsgraph_get``) unless a test says RENDER. Engine observers are placed directly with
``to_metres`` (no observer layer). Band: the reference band 380-780 nm in one bin, so a Blender
quantity Q (spread as Q / 400 per nm) integrates back to Q. Monte-Carlo readings are compared with
their closed forms within 4 reported standard errors (fixed seeds, so the tests are deterministic).
"""

import math

import bpy
import numpy as np
import pytest
from scipy import integrate

from etendue import engine as et
from etendue.addon import translate as tr
from etendue.addon import settings as run_settings
from etendue.addon.translate import surfaces, units
from etendue.addon.translate import vdb as volume_files
from etendue.engine.surfaces import fresnel
from etendue.engine.media.medium import Medium
from etendue.engine.spectral.spectrum import Binning
from etendue.engine.spectral.colour import spectrum_to_linear_rec709

BAND = et.Band(380.0, 780.0, 1)
RGB_BAND = et.Band(380.0, 780.0, 400)
UP = (math.pi, 0.0, 0.0)  # Euler rotation turning an observer's local -Z (its view) to world +Z
TRI = ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])


@pytest.fixture(scope="module")
def properties(extension):
    """Étendue's property groups, registered here if ``etendue.register()`` does not (yet) do it."""
    own = "etendue" not in bpy.types.Object.bl_rna.properties
    if own:
        from etendue.addon import properties as props

        props.register()
    yield
    if own:
        props.unregister()


@pytest.fixture
def scene(blank, properties):
    return blank


def depsgraph():
    return bpy.context.evaluated_depsgraph_get()


def mesh_object(name, vertices, faces, location=(0.0, 0.0, 0.0), collection=None, material=None):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(v) for v in vertices], [], [tuple(f) for f in faces])
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    (collection or bpy.context.scene.collection).objects.link(obj)
    if material is not None:
        mesh.materials.append(material)
    return obj


def uv_sphere(name, radius, location=(0.0, 0.0, 0.0), segments=32, rings=16, centre=(0.0, 0.0, 0.0)):
    """Vertices and quads/triangles of a UV sphere (z poles) centred on ``centre`` in local coordinates."""
    verts = [(0.0, 0.0, radius)]
    for i in range(1, rings):
        theta = math.pi * i / rings
        for j in range(segments):
            phi = 2 * math.pi * j / segments
            verts.append((radius * math.sin(theta) * math.cos(phi), radius * math.sin(theta) * math.sin(phi),
                          radius * math.cos(theta)))
    verts.append((0.0, 0.0, -radius))
    verts = [tuple(v + c for v, c in zip(p, centre)) for p in verts]
    faces = [(0, 1 + j, 1 + (j + 1) % segments) for j in range(segments)]
    for i in range(rings - 2):
        a, b = 1 + i * segments, 1 + (i + 1) * segments
        faces += [(a + j, b + j, b + (j + 1) % segments, a + (j + 1) % segments) for j in range(segments)]
    last, bottom = 1 + (rings - 2) * segments, len(verts) - 1
    faces += [(last + j, bottom, last + (j + 1) % segments) for j in range(segments)]
    return verts, faces


def nodes_of(idblock):
    """The node tree of a new material / world (bpy 4.5 creates them without one until use_nodes)."""
    if bpy.app.version < (5, 0, 0):
        idblock.use_nodes = True
    return idblock.node_tree


def bare_material(name):
    """A node material holding only its output node: (material, node tree)."""
    mat = bpy.data.materials.new(name)
    tree = nodes_of(mat)
    for node in list(tree.nodes):
        if node.bl_idname != "ShaderNodeOutputMaterial":
            tree.nodes.remove(node)
    return mat, tree


def add_node(tree, idname, **inputs):
    """A new node of ``tree`` with the given input default values (keys: socket names or identifiers)."""
    node = tree.nodes.new(idname)
    for key, value in inputs.items():
        node.inputs[key].default_value = value
    return node


def to_surface(tree, node):
    tree.links.new(node.outputs[0], tree.nodes["Material Output"].inputs["Surface"])


def emission_material(name, strength, colour=(1.0, 1.0, 1.0)):
    return shader_material(name, "ShaderNodeEmission", Color=(*colour, 1.0), Strength=strength)


def shader_material(name, idname, **inputs):
    mat, tree = bare_material(name)
    to_surface(tree, add_node(tree, idname, **inputs))
    return mat


def empty(name, location=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0)):
    obj = bpy.data.objects.new(name, None)
    obj.location, obj.rotation_euler = location, rotation
    bpy.context.scene.collection.objects.link(obj)
    return obj


def rgb(spectrum):
    """Linear Rec.709 RGB of a spectral function over the reference band, times 400 nm."""
    return spectrum_to_linear_rec709(spectrum.bin_average(RGB_BAND), RGB_BAND) * 400.0


def index_of(dielectric, nm=587.6):
    """A Dielectric's index at ``nm`` (vacuum wavelength)."""
    return float(dielectric.ior(np.array([nm]))[0])


def within_sigma(reading, expected, k=4.0):
    assert reading.power_error_W > 0
    z = (reading.power_W - expected) / reading.power_error_W
    assert abs(z) < k, f"power {reading.power_W!r} +/- {reading.power_error_W!r} vs {expected!r} (z = {z:.2f})"


# ----------------------------------------------------------------------------------------------------
# Transforms and units


def test_to_metres_scales_the_whole_affine_map():
    """to_metres(M, s) = s M: a local vertex v (BU) lands at s (M v) metres; the last row stays 0 0 0 1."""
    from mathutils import Euler, Matrix, Vector

    m = Matrix.LocRotScale(Vector((1.0, -2.0, 3.0)), Euler((0.3, -0.4, 1.2)), Vector((2.0, 0.5, 1.5)))
    v = np.array([0.7, -0.1, 0.25])
    t = run_settings.to_metres(m, 0.01)
    expected = 0.01 * (np.array(m) @ np.append(v, 1.0))[:3]
    np.testing.assert_allclose(t.point(v), expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(t.matrix[3], (0, 0, 0, 1))


# ----------------------------------------------------------------------------------------------------
# An emitting sphere seen by a fibre (power closed form), at two unit scales, instanced and parented

S = 400.0  # Emission strength (W/m^2/sr over 380-780 nm): 1 W/m^2/sr/nm
R, D = 0.1, 2.0  # sphere radius and fibre distance (m)
FIBRE_R, FIBRE_THETA = 1e-3, math.radians(5.0)


def sphere_power():
    """P = S pi r_f^2 pi (R/D)^2 (W over 380-780 nm) for a fibre of radius r_f on the axis of a sphere.

    A uniform Lambertian sphere of radius R at distance D subtends a cap of angular radius
    alpha = asin(R/D) = 2.9 deg, inside the 5 deg acceptance, whose projected solid angle is
    pi sin^2(alpha) = pi R^2 / D^2; times the face area pi r_f^2 and the radiance S (integrated over
    the band). Across the 1 mm face the cap moves by < 1e-3 rad: relative change ~ (r_f/D)^2, < 1e-6.
    """
    return S * math.pi * FIBRE_R**2 * math.pi * (R / D) ** 2


def fibre_power(translation, fibre_object, samples=100_000, seed=3):
    matrix = fibre_object.evaluated_get(depsgraph()).matrix_world
    placed = run_settings.to_metres(matrix, translation.metres_per_unit)
    fibre = et.Fibre(FIBRE_R, FIBRE_THETA, sampling="targeted", transform=placed)
    return et.observe(translation.scene, fibre, samples, band=BAND, seed=seed, max_depth=1)


def _sphere_scene(kind, override=True):
    """The same sphere-and-fibre geometry in metres, built four ways; returns (translation, fibre empty)."""
    sc = bpy.context.scene
    mat = emission_material("Glow", S)
    unit = 1.0
    if kind == "millimetres":
        unit = 0.001
        sc.unit_settings.scale_length = unit
    k = 1.0 / unit  # BU per metre
    verts, faces = uv_sphere("ball", R * k)
    if kind == "instance":
        source = bpy.data.collections.new("Source")  # not linked to the scene: only instanced
        ball = mesh_object("Ball", verts, faces, collection=source, material=mat)
        holder = empty("Holder", location=(0.5, -1.0, 0.0))
        holder.instance_type, holder.instance_collection = "COLLECTION", source
        centre = (0.5, -1.0, 0.0)
    elif kind == "parented":
        # A mesh of radius 2R centred at local (0.3, 0, 0), the object scaled by 0.5 and rotated, at
        # (0, -1, 0) under a parent at (1, 0, 0) rotated 90 deg about Z. The fibre is put above the
        # world position Blender gives the local centre (matrix_world @ (0.3, 0, 0)): it sees the
        # sphere only if the translation applies parent, rotation, scale and the off-origin centre.
        verts, faces = uv_sphere("ball", 2 * R, centre=(0.3, 0.0, 0.0))
        parent = empty("Parent", location=(1.0, 0.0, 0.0), rotation=(0.0, 0.0, math.pi / 2))
        ball = mesh_object("Ball", verts, faces, location=(0.0, -1.0, 0.0), material=mat)
        ball.parent = parent
        ball.scale = (0.5, 0.5, 0.5)
        ball.rotation_euler = (0.4, 0.0, -0.7)  # the child's own rotation about its origin, then offset
        centre = None
    else:
        ball = mesh_object("Ball", verts, faces, material=mat)
        centre = (0.0, 0.0, 0.0)
    if override:
        ball.etendue.shape = "SPHERE"
    if centre is None:
        bpy.context.view_layer.update()
        local_centre = np.array([0.3, 0.0, 0.0, 1.0])
        centre = tuple((np.array(ball.matrix_world) @ local_centre)[:3])
    fibre = empty("Fibre", location=tuple(k * c for c in centre[:2]) + (k * (centre[2] + D),))
    return tr.translate(depsgraph()), fibre


@pytest.mark.parametrize("kind", ["metres", "millimetres", "instance", "parented"])
def test_fibre_power_of_an_exact_sphere(scene, kind):
    """P = S pi r_f^2 pi (R/D)^2 (sphere_power) within 4 sigma, for a SPHERE-override emitter placed
    four ways: plain at scale_length 1; scale_length 0.001 with every length x 1000 (BU) so the metres
    are the same; as a collection instance of an unlinked collection; as a rotated, scaled child of a
    rotated parent with its mesh off its origin (the sphere's centre is the local bounding-box centre).
    """
    translation, fibre = _sphere_scene(kind)
    assert translation.warnings == []
    [primitive] = translation.scene.primitives
    assert isinstance(primitive.shape, et.Sphere)
    assert primitive.world_bounding_sphere()[1] == pytest.approx(R, rel=1e-6)
    reading = fibre_power(translation, fibre)
    within_sigma(reading, sphere_power())


def test_fibre_power_of_a_mesh_sphere_is_unit_independent(scene):
    """The evaluated UV-sphere mesh (32 x 16) gives the same power at scale_length 1 and 0.001 (lengths
    x 1000): |P1 - P2| < 4 sqrt(e1^2 + e2^2). Both lie within 1.5 % of the exact sphere's closed form,
    the facets' silhouette (a 32-gon seen from the pole) having (32 / 2 pi) sin(2 pi / 32) = 0.9936 of
    the circle's area.
    """
    readings = []
    for kind in ("metres", "millimetres"):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        translation, fibre = _sphere_scene(kind, override=False)
        [primitive] = translation.scene.primitives
        assert isinstance(primitive.shape, et.TriangleMesh)
        readings.append(fibre_power(translation, fibre))
    a, b = readings
    assert abs(a.power_W - b.power_W) < 4 * math.hypot(a.power_error_W, b.power_error_W)
    for reading in readings:
        assert reading.power_W == pytest.approx(sphere_power() * 0.9936, rel=0.015)


# ----------------------------------------------------------------------------------------------------
# Instancing


def placements(scene_):
    """Every placed shape of an engine scene as (shape, material, Transform origin, name): its primitives,
    then each Instances group placement by placement."""
    placed = list(scene_.primitives) + [g.placement(k) for g in scene_.instances for k in range(len(g))]
    return [(p.shape, p.material, tuple(p.transform.origin), p.name) for p in placed]


def test_collection_instances_share_one_triangle_mesh(scene):
    """Two collection instances of one mesh: one Instances group (no primitive), one TriangleMesh, two
    matrices (the empties' translations (10, 0, 5) and (20, 0, 5) in metres with scale_length 1)."""
    source = bpy.data.collections.new("Source")
    scene.collection.children.link(source)
    mesh_object("Quad", [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [(0, 1, 2, 3)], location=(0, 0, 5),
                collection=source)
    bpy.context.view_layer.layer_collection.children["Source"].exclude = True
    for i in (1, 2):
        holder = empty(f"Holder{i}", location=(10.0 * i, 0.0, 0.0))
        holder.instance_type, holder.instance_collection = "COLLECTION", source
    translation = tr.translate(depsgraph())
    [group] = translation.scene.instances
    assert translation.scene.primitives == [] and len(group) == 2
    assert sorted(origin for _, _, origin, _ in placements(translation.scene)) == [(10.0, 0.0, 5.0),
                                                                                  (20.0, 0.0, 5.0)]


def test_geometry_nodes_instances_share_one_triangle_mesh(scene):
    """Instance on Points of a cube on a 3-point line: one Instances group of three placements of one
    TriangleMesh (12 triangles); the modifier object's own (empty) mesh adds nothing."""
    holder = mesh_object("Holder", [], [])
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    out = tree.nodes.new("NodeGroupOutput")
    line = tree.nodes.new("GeometryNodeMeshLine")
    line.inputs["Count"].default_value = 3
    cube = tree.nodes.new("GeometryNodeMeshCube")
    points = tree.nodes.new("GeometryNodeInstanceOnPoints")
    tree.links.new(line.outputs[0], points.inputs["Points"])
    tree.links.new(cube.outputs[0], points.inputs["Instance"])
    tree.links.new(points.outputs[0], out.inputs[0])
    holder.modifiers.new("Scatter", "NODES").node_group = tree
    built = tr.translate(depsgraph()).scene
    [group] = built.instances
    assert built.primitives == [] and len(group) == 3
    assert len(group.shape.triangles) == 12


@pytest.mark.parametrize("as_instance", [False, True])
def test_every_kind_of_instance_of_one_mesh_shares_one_triangle_mesh(scene, as_instance):
    """One unit cube (12 triangles) placed six ways at once: the object, a linked duplicate (its mesh
    datablock shared) at (3, 0, 0), a geometry-nodes Object Info -> Instance on Points over a 3-point line
    (z = 0, 1, 2) under a holder at (0, -5, 0), and a collection instance of the cube's collection at
    (0, 5, 0). Object Info hands the points either the object as an instance or (``As Instance`` off) a
    copy of its mesh in a datablock of its own: both give six placements of one TriangleMesh, each at the
    origin its construction here gives, in one Instances group."""
    cube = ([(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)],
            [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
    source = bpy.data.collections.new("Source")
    scene.collection.children.link(source)
    box = mesh_object("Box", *cube, collection=source)
    duplicate = bpy.data.objects.new("Duplicate", box.data)
    duplicate.location = (3.0, 0.0, 0.0)
    scene.collection.objects.link(duplicate)
    holder = mesh_object("Holder", [], [], location=(0.0, -5.0, 0.0))
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    line = tree.nodes.new("GeometryNodeMeshLine")
    line.inputs["Count"].default_value = 3
    info = tree.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = box
    info.inputs["As Instance"].default_value = as_instance
    points = tree.nodes.new("GeometryNodeInstanceOnPoints")
    tree.links.new(line.outputs[0], points.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], points.inputs["Instance"])
    tree.links.new(points.outputs[0], tree.nodes.new("NodeGroupOutput").inputs[0])
    holder.modifiers.new("Scatter", "NODES").node_group = tree
    holder_of_collection = empty("Collection", location=(0.0, 5.0, 0.0))
    holder_of_collection.instance_type, holder_of_collection.instance_collection = "COLLECTION", source
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    [group] = translation.scene.instances
    assert translation.scene.primitives == [] and len(group.shape.triangles) == 12
    assert sorted(origin for _, _, origin, _ in placements(translation.scene)) == sorted(
        [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, -5.0, 0.0), (0.0, -5.0, 1.0), (0.0, -5.0, 2.0), (0.0, 5.0, 0.0)])


def test_instances_differing_in_material_are_grouped_by_material(scene):
    """Three objects sharing one two-slot mesh datablock (a triangle per slot, slot 0 at z = 0, slot 1
    at z = 1): data materials Red (slot 0) and Blue (slot 1). 'A' and 'B' (at x = 0, 5) use them; 'C'
    (x = 9) links Green to slot 1 on the object. Groups: A and B are one Instances group per slot (two
    placements each, Red and Blue); C's slot 0 shares Red's mesh but is a Primitive of its own (its group
    is C alone), and its slot 1 is Green. Every placement keeps its slot's mesh, its material and its
    origin (the slots told apart by their meshes' centres); three engine materials in all (one per Blender
    material: the add-on converts each once)."""
    mesh = bpy.data.meshes.new("Pair")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1)], [], [(0, 1, 2), (3, 4, 5)])
    colours = {name: bpy.data.materials.new(name) for name in ("Red", "Blue", "Green")}
    mesh.materials.append(colours["Red"])
    mesh.materials.append(colours["Blue"])
    mesh.polygons[1].material_index = 1
    for name, x in (("A", 0.0), ("B", 5.0), ("C", 9.0)):
        obj = bpy.data.objects.new(name, mesh)
        obj.location = (x, 0.0, 0.0)
        scene.collection.objects.link(obj)
    c = bpy.data.objects["C"]
    c.material_slots[1].link = "OBJECT"
    c.material_slots[1].material = colours["Green"]
    translation = tr.translate(depsgraph())
    built = translation.scene
    assert translation.warnings == []
    assert sorted(len(g) for g in built.instances) == [2, 2] and [p.name for p in built.primitives] == ["C", "C"]
    slot = {(x, z): (shape, material) for shape, material, (x, _, _), _ in placements(built)
            for z in [int(shape.centre[2] > 0.5)]}
    assert sorted(slot) == [(0.0, 0), (0.0, 1), (5.0, 0), (5.0, 1), (9.0, 0), (9.0, 1)]
    for z in (0, 1):
        assert all(slot[(x, z)][0] is slot[(0.0, z)][0] for x in (5.0, 9.0))  # one mesh per slot
    red, blue, green = slot[(0.0, 0)][1], slot[(0.0, 1)][1], slot[(9.0, 1)][1]
    assert slot[(5.0, 0)][1] is red and slot[(9.0, 0)][1] is red and slot[(5.0, 1)][1] is blue
    assert len({id(red), id(blue), id(green)}) == 3


# ----------------------------------------------------------------------------------------------------
# Lights (soft falloff off) seen by a 1 mm pixel facing up at the origin


PIX = 1e-3
H = 2.0


def pixel_reading(translation, samples=1000, sampling="cosine", location=(0.0, 0.0, 0.0), seed=5):
    obj = empty("Pixel", location=location, rotation=UP)
    bpy.context.view_layer.update()
    pixel = et.Pixel(PIX, PIX, sampling=sampling,
                     transform=run_settings.to_metres(obj.matrix_world, translation.metres_per_unit))
    return et.observe(translation.scene, pixel, samples, band=BAND, seed=seed, max_depth=1)


def light_object(kind, location=(0.0, 0.0, H), rotation=(0.0, 0.0, 0.0), **settings):
    light = bpy.data.lights.new(kind.lower(), kind)
    for key, value in settings.items():
        setattr(light, key, value)
    obj = bpy.data.objects.new(kind.title(), light)
    obj.location, obj.rotation_euler = location, rotation
    # Blender makes lights invisible to camera rays by default, and observers' own rays are camera rays:
    # the pixels here look at the lights.
    obj.visible_camera = True
    bpy.context.scene.collection.objects.link(obj)
    return obj


@pytest.mark.parametrize("exposure, normalize", [(0.0, True), (1.0, True), (0.0, False)])
def test_point_light_inverse_square(scene, exposure, normalize):
    """Point light of power P, radius 0, H = 2 m above the pixel: E = I / H^2 with I = P 2^e / (4 pi)
    (normalize on) or P 2^e / pi (off: Cycles' invarea = 1 with its r = 0 area of 4). Power = E A
    (a delta light: deterministic up to the ~(w/H)^2 = 2.5e-7 change of E across the pixel)."""
    P = 100.0
    light_object("POINT", energy=P, shadow_soft_size=0.0, exposure=exposure, normalize=normalize)
    translation = tr.translate(depsgraph())
    [light] = translation.scene.lights
    assert light.spot is None
    intensity = P * 2**exposure / (4 * math.pi if normalize else math.pi)
    assert light.intensity.integral(380, 780) == pytest.approx(intensity, rel=1e-12)
    assert pixel_reading(translation).power_W == pytest.approx(intensity / H**2 * PIX**2, rel=1e-5)


def test_point_light_sphere_soft_falloff_off(scene):
    """Point of radius r = 0.1 m, soft falloff off: an emitting sphere of L = P / (4 pi^2 r^2), whose
    on-axis irradiance is L pi sin^2(alpha) = L pi r^2 / H^2 = P / (4 pi H^2) (exactly the point's).
    Power = E A within 4 sigma (targeted pixel), no warning. With the light's visible_camera off the
    pixel's own rays (camera rays) do not see the sphere: power exactly 0."""
    P = 100.0
    obj = light_object("POINT", energy=P, shadow_soft_size=0.1, use_soft_falloff=False)
    translation = tr.translate(depsgraph())
    assert translation.scene.lights == []
    [sphere] = translation.scene.primitives
    assert isinstance(sphere.shape, et.Sphere) and sphere.shape.radius == pytest.approx(0.1)
    assert sphere.material.emission.integral(380, 780) == pytest.approx(P / (4 * math.pi**2 * 0.01), rel=1e-6)
    assert translation.warnings == []
    reading = pixel_reading(translation, samples=20_000, sampling="targeted")
    within_sigma(reading, P / (4 * math.pi * H**2) * PIX**2)
    obj.visible_camera = False
    hidden = tr.translate(depsgraph())
    assert pixel_reading(hidden, samples=2000, sampling="targeted").power_W == 0.0


def test_point_light_soft_falloff_on_is_a_point_with_a_warning(scene):
    """Soft falloff on, r > 0: a delta point of the same intensity P / (4 pi), and a warning."""
    light_object("POINT", energy=10.0, shadow_soft_size=0.2, use_soft_falloff=True)
    translation = tr.translate(depsgraph())
    [light] = translation.scene.lights
    assert light.intensity.integral(380, 780) == pytest.approx(10.0 / (4 * math.pi), rel=1e-6)
    assert any("soft falloff" in w for w in translation.warnings)


def test_spot_light_on_axis_in_the_blend_and_outside(scene):
    """Spot, spot_size 60 deg (half-angle a = 30 deg), blend 0.5, power P, H above the axis:
    on axis E = I / H^2 with I = P / (4 pi) (no cone renormalisation); at angle theta from the axis
    (pixel at x = H tan theta) E = I s(t) cos^3(theta) / H^2 with Cycles' smoothstep s(t) = 3t^2 - 2t^3,
    t = (cos theta - cos a) / ((1 - cos a) blend); outside the cone (theta = 35 deg) E = 0."""
    P, a, blend = 50.0, math.radians(30.0), 0.5
    light_object("SPOT", energy=P, shadow_soft_size=0.0, spot_size=2 * a, spot_blend=blend)
    translation = tr.translate(depsgraph())
    [light] = translation.scene.lights
    assert light.spot.half_angle == pytest.approx(a, rel=1e-6) and light.spot.blend == pytest.approx(blend)
    intensity = P / (4 * math.pi)
    assert pixel_reading(translation).power_W == pytest.approx(intensity / H**2 * PIX**2, rel=1e-5)
    theta = math.radians(25.0)
    t = (math.cos(theta) - math.cos(a)) / ((1 - math.cos(a)) * blend)
    smooth = 3 * t * t - 2 * t**3
    reading = pixel_reading(translation, location=(H * math.tan(theta), 0.0, 0.0))
    assert reading.power_W == pytest.approx(intensity * smooth * math.cos(theta) ** 3 / H**2 * PIX**2, rel=2e-3)
    outside = pixel_reading(translation, location=(H * math.tan(math.radians(35.0)), 0.0, 0.0))
    assert outside.power_W == 0.0


def square_irradiance(L, a, b, d):
    """On-axis irradiance under a uniform Lambertian a x b rectangle parallel to the receiver at height d.

    dE = L cos(theta_r) cos(theta_s) dA / r^2 = L d^2 / (x^2 + y^2 + d^2)^2 dx dy. For a quarter
    rectangle [0, a/2] x [0, b/2] the integral is the standard parallel-rectangle configuration factor
    times pi: (L/2) [X/sqrt(1+X^2) atan(Y/sqrt(1+X^2)) + Y/sqrt(1+Y^2) atan(X/sqrt(1+Y^2))] with
    X = a/(2d), Y = b/(2d) (integrate over y first: int dy/(y^2 + c^2)^2 in closed form, then over x).
    Four quarters give E = 2 L [...]. Small source: E -> L a b / d^2. Checked here against scipy.
    """
    X, Y = a / (2 * d), b / (2 * d)
    sx, sy = math.sqrt(1 + X * X), math.sqrt(1 + Y * Y)
    return 2 * L * (X / sx * math.atan(Y / sx) + Y / sy * math.atan(X / sy))


def test_square_irradiance_closed_form_matches_quadrature():
    """square_irradiance equals the dblquad of L d^2 / (x^2 + y^2 + d^2)^2 over the rectangle."""
    L, a, b, d = 3.0, 0.7, 1.3, 0.9
    value, _ = integrate.dblquad(lambda y, x: L * d * d / (x * x + y * y + d * d) ** 2, -a / 2, a / 2, -b / 2, b / 2,
                                 epsabs=0, epsrel=1e-12)
    assert square_irradiance(L, a, b, d) == pytest.approx(value, rel=1e-10)


@pytest.mark.parametrize("shape, normalize",
                         [("SQUARE", True), ("DISK", True), ("RECTANGLE", False), ("ELLIPSE", True)])
def test_area_light_on_axis_irradiance(scene, shape, normalize):
    """Area light of power P facing down at H, object scale (1.5, 1, 1), scale_length 0.5 (so the
    light's sizes in metres are half the BU ones and H_BU = 2H). One-sided Lambertian of radiance
    L = P / (pi A) (A in m^2 with object scale; x pi/4 for round shapes) or P / pi with normalize off.
    On-axis irradiance: square / rectangle of sides a x b: square_irradiance; disk of radius R:
    pi L R^2 / (H^2 + R^2); ellipse of semi-axes (p, q): the quadrature of L H^2 / (x^2 + y^2 + H^2)^2
    over it. Power = E A_pixel within 4 sigma (targeted pixel)."""
    P, s = 80.0, 0.5
    scene.unit_settings.scale_length = s
    size, size_y = 1.0, 0.6  # BU
    obj = light_object("AREA", location=(0.0, 0.0, H / s), energy=P, shape=shape, size=size, size_y=size_y,
                       normalize=normalize)
    obj.scale = (1.5, 1.0, 1.0)
    translation = tr.translate(depsgraph())
    assert translation.metres_per_unit == s
    [prim] = translation.scene.primitives
    a = size * 1.5 * s
    b = (size_y if shape in ("RECTANGLE", "ELLIPSE") else size) * s
    area = a * b * (math.pi / 4 if shape in ("DISK", "ELLIPSE") else 1.0)
    L = P / (math.pi * area) if normalize else P / math.pi
    assert prim.material.emission.integral(380, 780) == pytest.approx(L, rel=1e-6)
    assert not prim.material.two_sided and prim.material.bsdf is None
    if shape in ("SQUARE", "RECTANGLE"):
        expected = square_irradiance(L, a, b, H)
    else:
        p, q = a / 2, b / 2
        expected, _ = integrate.dblquad(
            lambda y, x: L * H * H / (x * x + y * y + H * H) ** 2, -p, p,
            lambda x: -q * math.sqrt(max(0.0, 1 - (x / p) ** 2)), lambda x: q * math.sqrt(max(0.0, 1 - (x / p) ** 2)),
            epsabs=0, epsrel=1e-10)
        if shape == "DISK":
            assert p != q  # the object scale makes the "disk" an ellipse; check the round case too
            R = q
            assert math.pi * L * R**2 / (H**2 + R**2) == pytest.approx(
                integrate.dblquad(lambda y, x: L * H * H / (x * x + y * y + H * H) ** 2, -R, R,
                                  lambda x: -math.sqrt(R * R - x * x), lambda x: math.sqrt(R * R - x * x),
                                  epsabs=0, epsrel=1e-10)[0], rel=1e-8)
    reading = pixel_reading(translation, samples=40_000, sampling="targeted")
    within_sigma(reading, expected * PIX**2)
    # Seen from above (behind the light) nothing arrives: one-sided, facing -Z.
    behind = empty("Above", location=(0.0, 0.0, 2 * H / s))
    bpy.context.view_layer.update()
    pixel = et.Pixel(PIX, PIX, sampling="targeted", transform=run_settings.to_metres(behind.matrix_world, s))
    assert et.observe(translation.scene, pixel, 2000, band=BAND, seed=1, max_depth=1).power_W == 0.0


def test_round_disk_area_light(scene):
    """Unscaled DISK area light of size 2R (R = 0.3 m): E = pi L R^2 / (H^2 + R^2), L = P / (pi^2 R^2)."""
    P, R = 30.0, 0.3
    light_object("AREA", energy=P, shape="DISK", size=2 * R)
    translation = tr.translate(depsgraph())
    [prim] = translation.scene.primitives
    assert isinstance(prim.shape, et.Disk)
    L = P / (math.pi * math.pi * R * R)
    reading = pixel_reading(translation, samples=40_000, sampling="targeted")
    within_sigma(reading, math.pi * L * R**2 / (H**2 + R**2) * PIX**2)


def test_area_spread_reaches_the_material_and_a_beam_is_widened_with_a_warning(scene):
    """An area light's Spread becomes its emitter's spread (rad); below 0.1 deg (Blender allows 0, a
    collimated beam) it is traced at 0.1 deg and says so once; 180 deg is Lambertian (pi)."""
    for spread, expected in ((math.radians(120.0), math.radians(120.0)), (0.0, math.radians(0.1)),
                             (math.pi, math.pi)):
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        light_object("AREA", energy=10.0, size=0.5, spread=spread)
        translation = tr.translate(depsgraph())
        [prim] = translation.scene.primitives
        assert prim.material.spread == pytest.approx(expected, rel=1e-6)
        beams = [w for w in translation.warnings if "spread below" in w]
        assert len(beams) == (1 if spread == 0.0 else 0), translation.warnings


@pytest.mark.parametrize("angle", [0.0, math.radians(2.0)])
def test_sun_cosine_law(scene, angle):
    """Sun of strength S tilted by theta = 30 deg from the zenith: E = S cos(theta) on the upward pixel.
    A delta (angle 0) is exact; a disk of angular radius angle/2 entirely above the horizon has the
    projected solid angle pi sin^2(angle/2) cos(theta), so E = S cos(theta) again (within 4 sigma)."""
    strength, theta = 3.0, math.radians(30.0)
    light_object("SUN", rotation=(theta, 0.0, 0.0), energy=strength, angle=angle)
    translation = tr.translate(depsgraph())
    [sun] = translation.scene.lights
    np.testing.assert_allclose(sun.direction, (0.0, math.sin(theta), -math.cos(theta)), atol=1e-7)
    assert sun.angular_radius == pytest.approx(angle / 2, abs=1e-7)
    expected = strength * math.cos(theta) * PIX**2
    if angle == 0:
        assert pixel_reading(translation).power_W == pytest.approx(expected, rel=1e-6)
    else:
        within_sigma(pixel_reading(translation, samples=20_000, sampling="targeted"), expected)


def test_light_colour_and_temperature(scene):
    """Colour c = (1, 0.5, 1) at 2800 K with use_temperature: the intensity's RGB (over 380-780 nm, x 400)
    is P/(4 pi) c x Light.temperature_color, which is luminance-normalised (Y = 1), within 1 % of the
    largest component."""
    obj = light_object("POINT", energy=40.0, shadow_soft_size=0.0, color=(1.0, 0.5, 1.0), use_temperature=True,
                       temperature=2800.0)
    [light] = tr.translate(depsgraph()).scene.lights
    expected = 40.0 / (4 * math.pi) * np.array([1.0, 0.5, 1.0]) * np.array(obj.data.temperature_color)
    got = rgb(light.intensity)
    np.testing.assert_allclose(got, expected, atol=0.01 * expected.max())
    assert np.array([0.2126, 0.7152, 0.0722]) @ units.blackbody_rgb(2800.0) == pytest.approx(1.0)


# ----------------------------------------------------------------------------------------------------
# Materials and world


def test_white_emission_is_flat_and_renders_back(scene):
    """White Emission of strength S = 7: the radiance is the constant S / 400 W/m^2/sr/nm, two-sided,
    and its RGB over 380-780 nm (x 400) is (S, S, S) within 1 %."""
    mesh_object("Lamp", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)], material=emission_material("W", 7.0))
    [prim] = tr.translate(depsgraph()).scene.primitives
    emission = prim.material.emission
    assert emission.is_constant and emission.value == pytest.approx(7.0 / 400)
    assert prim.material.two_sided and prim.material.bsdf is None
    np.testing.assert_allclose(rgb(emission), (7.0, 7.0, 7.0), rtol=0.01)


def test_principled_base_colour_and_emission(scene):
    """Principled base colour (0.8, 0.2, 0.1) -> the engine's Principled whose base colour renders back to
    that RGB within 2 %, the other inputs at Blender's defaults (roughness 0.5, IOR 1.5, Specular IOR
    Level 0.5, Multiscatter GGX); Emission Color (0.2, 0.4, 1) x Strength 5 -> an emission of RGB (1, 2,
    5) within 2 %."""
    mat = shader_material("Paint", "ShaderNodeBsdfPrincipled", **{
        "Base Color": (0.8, 0.2, 0.1, 1.0), "Emission Color": (0.2, 0.4, 1.0, 1.0), "Emission Strength": 5.0})
    mesh_object("Panel", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)], material=mat)
    [prim] = tr.translate(depsgraph()).scene.primitives
    bsdf = prim.material.bsdf
    assert type(bsdf) is et.Principled and bsdf.multiscatter and bsdf.metallic == 0.0 and bsdf.coat_weight == 0.0
    assert (bsdf.roughness, bsdf.ior, bsdf.specular_ior_level) == (0.5, 1.5, 0.5)
    got = spectrum_to_linear_rec709(bsdf.base_color.bin_average(RGB_BAND), RGB_BAND)
    np.testing.assert_allclose(got, (0.8, 0.2, 0.1), atol=0.02 * 0.8)
    np.testing.assert_allclose(rgb(prim.material.emission), (1.0, 2.0, 5.0), atol=0.02 * 5)


def test_material_kinds_and_their_warnings(scene):
    """Metallic Principled (roughness 0.3) -> one Principled of metallic 1 shared by the three objects
    using it (one Instances group: their meshes hold the same triangle); Diffuse -> Lambertian; sharp Glossy -> Mirror; default Glass -> Dielectric(1.5); no material ->
    Lambertian 0.8; a texture linked to an input -> the input's unlinked value. The only warning is the
    texture's."""
    metal = shader_material("Metal", "ShaderNodeBsdfPrincipled", **{"Base Color": (0.9, 0.6, 0.3, 1.0),
                                                                   "Metallic": 1.0, "Roughness": 0.3})
    for i in range(3):
        mesh_object(f"Metal{i}", *TRI, material=metal)
    mesh_object("Matte", *TRI, material=shader_material("Matte", "ShaderNodeBsdfDiffuse", Color=(0.5, 0.5, 0.5, 1)))
    mesh_object("Chrome", *TRI, material=shader_material("Chrome", "ShaderNodeBsdfGlossy", Roughness=0.0))
    mesh_object("Glass", *TRI, material=shader_material("Glass", "ShaderNodeBsdfGlass"))
    mesh_object("Bare", *TRI)
    textured = shader_material("Textured", "ShaderNodeBsdfDiffuse", Color=(0.2, 0.2, 0.2, 1))
    noise = textured.node_tree.nodes.new("ShaderNodeTexNoise")
    textured.node_tree.links.new(noise.outputs["Color"], textured.node_tree.nodes["Diffuse BSDF"].inputs["Color"])
    mesh_object("Textured", *TRI, material=textured)
    translation = tr.translate(depsgraph())
    by_name = {p.name: p.material.bsdf for p in translation.scene.primitives}
    [metals] = translation.scene.instances  # one mesh (the same triangle) and one material: one group
    assert len(metals) == 3 and metals.name == "Metal0 + 2 more" and "Metal1" not in by_name
    assert isinstance(metals.material.bsdf, et.Principled) and metals.material.bsdf.metallic == 1.0
    assert metals.material.bsdf.roughness == pytest.approx(0.3)
    assert isinstance(by_name["Matte"], et.Lambertian) and by_name["Matte"].reflectance.value == pytest.approx(0.5)
    assert isinstance(by_name["Chrome"], et.Mirror)
    assert isinstance(by_name["Glass"], et.Dielectric) and index_of(by_name["Glass"]) == pytest.approx(1.5)
    assert isinstance(by_name["Bare"], et.Lambertian) and by_name["Bare"].reflectance.value == pytest.approx(0.8)
    assert by_name["Textured"].reflectance.value == pytest.approx(0.2)
    [warning] = translation.warnings
    assert "'Textured'" in warning and "'Noise Texture'" in warning and "input 'Color'" in warning


def test_emission_spectrum_overrides(scene):
    """FLAT radiance L -> ConstantSpectrum(L); BLACKBODY T x scale -> BlackbodySpectrum(T, scale);
    TABULATED '400:1, 500 : 3; 450nm=2' -> the sorted piecewise-linear table (integral over 400-500 nm
    by trapezoids: 50 (1+2)/2 + 50 (2+3)/2 = 200)."""
    mat = emission_material("Lamp", 1.0)
    mesh_object("Lamp", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)], material=mat)
    settings = mat.etendue
    settings.emission_spectrum, settings.radiance = "FLAT", 2.5
    [prim] = tr.translate(depsgraph()).scene.primitives
    assert prim.material.emission.value == 2.5
    settings.emission_spectrum, settings.temperature, settings.scale = "BLACKBODY", 2800.0, 0.5
    [prim] = tr.translate(depsgraph()).scene.primitives
    assert prim.material.emission.temperature_K == 2800.0 and prim.material.emission.scale == 0.5
    settings.emission_spectrum, settings.table = "TABULATED", "400:1, 500 : 3; 450nm=2"
    [prim] = tr.translate(depsgraph()).scene.primitives
    np.testing.assert_array_equal(prim.material.emission.wavelengths_nm, (400, 450, 500))
    assert prim.material.emission.integral(380, 780) == pytest.approx(200.0)


@pytest.mark.parametrize("table", ["", "400:1", "400:1, 500", "400:1, 500:-2", "400:1, 500:nan", "400:1, 400:2",
                                   "400:1, abc:2", "-5:1, 500:2"])
def test_bad_emission_tables_raise_naming_the_material(scene, table):
    """Empty or one-point tables, a missing value, negative or NaN values, a repeated wavelength,
    non-numbers and non-positive wavelengths raise ValueError naming the material."""
    mat = emission_material("Bad lamp", 1.0)
    mat.etendue.emission_spectrum, mat.etendue.table = "TABULATED", table
    mesh_object("Lamp", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)], material=mat)
    with pytest.raises(ValueError, match="Bad lamp"):
        tr.translate(depsgraph())


def test_world_background(scene):
    """A World whose Background node has colour (0.5, 0.5, 0.5) and strength 4 -> a uniform background
    of 2 / 400 W/m^2/sr/nm, read by a pixel as radiance 2 over the band (power pi A x 2, exact for
    cosine sampling of a uniform hemisphere); a linked colour -> a warning and its default value."""
    world = bpy.data.worlds.new("Sky")
    scene.world = world
    background = nodes_of(world).nodes["Background"]
    background.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    background.inputs["Strength"].default_value = 4.0
    translation = tr.translate(depsgraph())
    assert translation.scene.background.value == pytest.approx(2.0 / 400)
    assert pixel_reading(translation, samples=1000).power_W == pytest.approx(math.pi * PIX**2 * 2.0, rel=1e-9)
    sky = world.node_tree.nodes.new("ShaderNodeTexSky")
    world.node_tree.links.new(sky.outputs[0], background.inputs["Color"])
    translation = tr.translate(depsgraph())
    assert translation.scene.background.value == pytest.approx(2.0 / 400)
    assert len(translation.warnings) == 1 and "'Color'" in translation.warnings[0]


# ----------------------------------------------------------------------------------------------------
# Surface shaders -> engine BSDFs


def convert(mat):
    """(engine Material, warnings) of a Blender material."""
    warnings = []
    return surfaces.convert_material(mat, warnings.append), warnings


def principled(name, **inputs):
    return shader_material(name, "ShaderNodeBsdfPrincipled", **inputs)


def shape_object(name, shape, half_size, location, material):
    """A cube mesh of half-size ``half_size`` traced as the exact ``shape`` fitted to its bounding box."""
    h = half_size
    verts = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    obj = mesh_object(name, verts, faces, location=location, material=material)
    obj.etendue.shape = shape
    return obj


def stored(mat, name, node="Principled BSDF"):
    """An input's value as Blender holds it (float32): a float, or a colour's (r, g, b)."""
    value = mat.node_tree.nodes[node].inputs[name].default_value
    return tuple(value)[:3] if hasattr(value, "__len__") else value


def normal_reflectance(conductor, binning):
    """Normal-incidence reflectance (bins,) of a conductor's n and k bound to ``binning``: the sample
    weight of the smooth conductor of the same index seen along its normal."""
    model = et.Conductor(conductor.n, conductor.k).bind(binning)
    return model.sample(np.array([[0.0], [0.0], [1.0]]), np.full((3, 1), 0.5)).weight[:, 0]


def test_principled_glass_and_metal(scene):
    """Principled transmission 1, IOR 1.5, roughness 0 (white base colour) on a sphere -> Dielectric(1.5)
    of alpha 0, no warning. Principled metallic 1, roughness 0.3, base colour c -> the engine's
    Principled of metallic 1 (Cycles' F82 metal, F0 = the base colour) and base colour reflectance(c).
    The colour-fitted conductor (:func:`conductor_index`, the Glossy BSDF's) of colour c has the normal
    reflectance ((n-1)^2 + k^2) / ((n+1)^2 + k^2) (engine Fresnel at cos 1) of reflectance(c): point
    values over 300-900 nm to 1e-12; the bound model's normal reflectance per 10 nm bin (the engine
    averages the reflectance itself over each bin) equals the bin averages of reflectance(c) to 1e-6. A
    white metal reflects 1 - 1e-9."""
    glass = principled("Glass", **{"Transmission Weight": 1.0, "IOR": 1.5, "Roughness": 0.0,
                                   "Base Color": (1.0, 1.0, 1.0, 1.0)})
    shape_object("Ball", "SPHERE", 0.25, (0.0, 0.0, 0.5), glass)
    colour = (0.9, 0.6, 0.3)
    metal = principled("Metal", **{"Metallic": 1.0, "Roughness": 0.3, "Base Color": (*colour, 1.0)})
    shape_object("Plate", "RECTANGLE", 0.5, (0.0, 0.0, 0.0), metal)
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    by_name = {p.name: p for p in translation.scene.primitives}
    assert isinstance(by_name["Ball"].shape, et.Sphere)
    dielectric = by_name["Ball"].material.bsdf
    assert type(dielectric) is et.Dielectric and index_of(dielectric) == 1.5 and dielectric.alpha == 0.0
    plate = by_name["Plate"].material.bsdf
    assert type(plate) is et.Principled and plate.metallic == 1.0 and plate.roughness == pytest.approx(0.3)
    target = units.reflectance(stored(metal, "Base Color"))  # the colour as Blender holds it (float32)
    assert plate.base_color is target
    conductor = et.Conductor(*surfaces.conductor_index(stored(metal, "Base Color")))
    wavelengths = np.linspace(300.0, 900.0, 601)
    eta = (conductor.n(wavelengths) + 1j * conductor.k(wavelengths))[:, None]
    np.testing.assert_allclose(fresnel.conductor(np.ones(1), eta)[:, 0], target(wavelengths), rtol=0, atol=1e-12)
    bins = et.Band(380.0, 780.0, 40)
    np.testing.assert_allclose(normal_reflectance(conductor, Binning(bins)), target.bin_average(bins),
                               rtol=0, atol=1e-6)
    white = et.Conductor(*surfaces.conductor_index((1.0, 1.0, 1.0)))
    assert normal_reflectance(white, Binning(BAND)) == pytest.approx(1.0, abs=2e-9)


def eye(location, width=0.01):
    """An Étendue PIXEL observer empty looking down (local -Z) from ``location``."""
    obj = empty("Eye", location=location)
    settings = obj.etendue.observer
    settings.kind, settings.width, settings.height, settings.sampling = "PIXEL", width, width, "COSINE"
    return obj


def reading_of(scene_, translation, band, samples=20_000):
    """Reading of ``scene_`` by the translation's only observer, as the Measure operator builds it."""
    from etendue.addon.observers import engine_observer

    [entry] = translation.observers
    observer = engine_observer(entry.settings, entry.matrix_world, translation.metres_per_unit)
    return et.observe(scene_, observer, samples, band=band, seed=11)


# Sizes and places exactly representable in float32 (Blender's precision), so both scenes hold equal numbers.
def _glass_sphere_over_a_lamp():
    """A Principled glass sphere (radius 0.25 m, IOR 1.5) at z = 0.5 m over a 1 m square Emission
    lamp of strength 400 (1 W/m^2/sr/nm) at z = 0; the engine scene built directly."""
    glass = principled("Glass", **{"Transmission Weight": 1.0, "IOR": 1.5, "Roughness": 0.0,
                                   "Base Color": (1.0, 1.0, 1.0, 1.0)})
    shape_object("Lamp", "RECTANGLE", 0.5, (0.0, 0.0, 0.0), emission_material("Glow", 400.0))
    shape_object("Ball", "SPHERE", 0.25, (0.0, 0.0, 0.5), glass)
    built = et.Scene()
    built.add_primitive(et.Primitive(et.Rectangle(1.0, 1.0), et.Material(emission=1.0, two_sided=True),
                                     et.translate(0.0, 0.0, 0.0)))
    built.add_primitive(et.Primitive(et.Sphere(0.25), et.Material(bsdf=et.Dielectric(1.5), two_sided=True),
                                     et.translate(0.0, 0.0, 0.5)))
    return built, BAND


def _metal_plate_under_a_lamp():
    """A 1 m square Principled metal plate (metallic 1, roughness 0.3, base colour (0.9, 0.6, 0.3)) at
    z = 0 under an emitting sphere (radius 0.125 m, strength 400) at (0.25, 0, 1); the engine scene built
    directly with the engine's Principled of metallic 1. Spectral: 6 bins over 400-700 nm."""
    metal = principled("Metal", **{"Metallic": 1.0, "Roughness": 0.3, "Base Color": (0.9, 0.6, 0.3, 1.0)})
    shape_object("Plate", "RECTANGLE", 0.5, (0.0, 0.0, 0.0), metal)
    shape_object("Lamp", "SPHERE", 0.125, (0.25, 0.0, 1.0), emission_material("Glow", 400.0))
    built = et.Scene()
    plate = et.Principled(units.reflectance(stored(metal, "Base Color")), roughness=stored(metal, "Roughness"),
                          metallic=1.0)
    built.add_primitive(et.Primitive(et.Rectangle(1.0, 1.0), et.Material(bsdf=plate, two_sided=True),
                                     et.translate(0.0, 0.0, 0.0)))
    built.add_primitive(et.Primitive(et.Sphere(0.125), et.Material(emission=1.0, two_sided=True),
                                     et.translate(0.25, 0.0, 1.0)))
    return built, et.Band(400.0, 700.0, 6)


@pytest.mark.parametrize("build, location", [(_glass_sphere_over_a_lamp, (0.0, 0.0, 1.5)),
                                              (_metal_plate_under_a_lamp, (-0.25, 0.0, 1.0))])
def test_readings_equal_the_engine_built_scene(scene, build, location):
    """A PIXEL observer (1 cm, cosine sampling) reading a translated scene -- a Principled glass sphere in
    front of an emitting square, or a Principled metal plate reflecting an emitting sphere into it --
    gives bit-identically the reading (same seed, same spectral power) of the same scene built with the
    engine's API (shapes, placements, emission and BSDFs), which is well resolved (> 10 sigma)."""
    built, band = build()
    eye(location)
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    assert [type(p.shape) for p in translation.scene.primitives] == [type(p.shape) for p in built.primitives]
    got, expected = reading_of(translation.scene, translation, band), reading_of(built, translation, band)
    assert got.power_W > 10 * got.power_error_W
    assert (got.power_W, got.power_error_W) == (expected.power_W, expected.power_error_W)
    np.testing.assert_array_equal(got.spectral_power_W_nm, expected.spectral_power_W_nm)


def test_mix_add_and_simple_shaders(scene):
    """Mix (Fac f) weights 1 - f and f, Add 1 and 1, flattened through nesting; a zero weight drops its
    shader and a lone shader of weight 1 is that BSDF itself; emission inside Mix / Add is weighted.
    Transparent -> Transparent(colour); Translucent -> ThinLambertian(0, colour); Glass (IOR 1.33,
    roughness 0.4) -> Dielectric(1.33, alpha 0.16), a red tint warned and ignored; Refraction ->
    Dielectric with a warning that its reflection is traced; rough Glossy -> Conductor of alpha r^2;
    an unlinked Mix input adds nothing."""
    def mix(tree, fac, first, second):
        node = add_node(tree, "ShaderNodeMixShader", Fac=fac)
        for socket, shader in zip(node.inputs[1:3], (first, second)):
            if shader is not None:
                tree.links.new(shader.outputs[0], socket)
        return node

    mat, tree = bare_material("Mixed")
    diffuse = add_node(tree, "ShaderNodeBsdfDiffuse", Color=(0.5, 0.5, 0.5, 1))
    mirror = add_node(tree, "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9, 1), Roughness=0.0)
    translucent = add_node(tree, "ShaderNodeBsdfTranslucent", Color=(0.6, 0.6, 0.6, 1))
    inner = mix(tree, 0.5, diffuse, mirror)
    to_surface(tree, mix(tree, 0.5, inner, translucent))
    material, warnings = convert(mat)
    bsdf = material.bsdf
    assert isinstance(bsdf, et.Mix) and warnings == [] and material.emission is None
    assert [type(c) for c in bsdf.components] == [et.Lambertian, et.Mirror, et.ThinLambertian]
    assert bsdf.weights == (0.25, 0.25, 0.5)
    assert bsdf.components[2].reflectance.value == 0.0
    assert bsdf.components[2].transmittance.value == pytest.approx(0.6)

    to_surface(tree, mix(tree, 0.0, diffuse, mirror))
    assert type(convert(mat)[0].bsdf) is et.Lambertian
    to_surface(tree, mix(tree, 0.25, diffuse, None))
    lone = convert(mat)[0].bsdf
    assert isinstance(lone, et.Mix) and lone.weights == (0.75,) and type(lone.components[0]) is et.Lambertian

    glow = add_node(tree, "ShaderNodeEmission", Strength=8.0)
    clear = add_node(tree, "ShaderNodeBsdfTransparent", Color=(0.5, 0.5, 0.5, 1))
    to_surface(tree, mix(tree, 0.5, glow, clear))
    material, _ = convert(mat)
    assert material.emission.value == pytest.approx(4.0 / 400)
    assert material.bsdf.weights == (0.5,) and material.bsdf.components[0].transmittance.value == pytest.approx(0.5)
    add = add_node(tree, "ShaderNodeAddShader")
    tree.links.new(glow.outputs[0], add.inputs[0])
    tree.links.new(translucent.outputs[0], add.inputs[1])
    to_surface(tree, add)
    material, _ = convert(mat)
    assert material.emission.value == pytest.approx(8.0 / 400) and type(material.bsdf) is et.ThinLambertian

    glass, warnings = convert(shader_material("Tinted", "ShaderNodeBsdfGlass", IOR=1.33, Roughness=0.4,
                                              Color=(1.0, 0.2, 0.2, 1.0)))
    assert type(glass.bsdf) is et.Dielectric
    assert index_of(glass.bsdf) == pytest.approx(1.33) and glass.bsdf.alpha == pytest.approx(0.16)
    nm = np.array([450.0, 550.0, 650.0])  # the colour tints reflection and refraction, without a warning
    red = units.reflectance((1.0, 0.2, 0.2))(nm)
    np.testing.assert_allclose(glass.bsdf.reflection_tint(nm), red)
    np.testing.assert_allclose(glass.bsdf.transmission_tint(nm), red)
    assert warnings == [] and red[2] > 2 * red[1]
    refraction, warnings = convert(shader_material("Bent", "ShaderNodeBsdfRefraction"))
    assert type(refraction.bsdf) is et.Dielectric and index_of(refraction.bsdf) == pytest.approx(1.45)
    assert not refraction.bsdf.reflects and warnings == []  # it refracts without Fresnel, as Cycles
    glossy, warnings = convert(shader_material("Brushed", "ShaderNodeBsdfGlossy", Roughness=0.5))
    assert type(glossy.bsdf) is et.Conductor and glossy.bsdf.alpha == 0.25 and warnings == []


def test_principled_layers(scene):
    """Alpha a = 0.5, metallic m = 0.5, transmission t = 0.5: weights a (m + (1-m)(1-t)) = 0.375 (a
    Principled of metallic m / (m + (1-m)(1-t)) = 2/3: metal a m = 0.25, specular and base a (1-m)(1-t) =
    0.125), a (1-m) t = 0.125 (Dielectric), 1 - a = 0.5 (Transparent(1)); the emission (strength 4) is
    weighted by a. The default base colour (0.8) tints the glass's refraction by its square root."""
    mat = principled("Layered", **{"Alpha": 0.5, "Metallic": 0.5, "Transmission Weight": 0.5,
                                   "Emission Strength": 4.0})
    material, warnings = convert(mat)
    bsdf = material.bsdf
    assert [type(c) for c in bsdf.components] == [et.Principled, et.Dielectric, et.Transparent]
    assert bsdf.weights == (0.375, 0.125, 0.5) and bsdf.components[0].metallic == pytest.approx(2.0 / 3.0)
    assert bsdf.components[2].transmittance.value == 1.0
    assert material.emission.value == pytest.approx(0.5 * 4.0 / 400)
    glass = bsdf.components[1]
    nm = np.array([450.0, 550.0, 650.0])
    np.testing.assert_allclose(glass.transmission_tint(nm), units.reflectance(np.sqrt([0.8] * 3))(nm))
    assert glass.reflection_tint.value == 1.0 and warnings == []


def test_library_and_tabulated_surfaces(scene):
    """Material.etendue.surface: LIBRARY_METAL Au, roughness 0.2 -> Conductor(*optical_data.metal('Au'),
    alpha 0.04), the nodes' emission kept; LIBRARY_GLASS N-BK7 -> a dispersive Dielectric whose index
    is the library's Sellmeier function (1.517 at 587.6 nm, higher at 450 nm), with no warning; TABULATED
    '400:0.2:3, 700:0.3:4' -> a Conductor interpolating n and k (0.25 and 3.5 at 550 nm) that refuses a
    band beyond its table. The enums list the library's names."""
    from etendue.engine.spectral import optical_data

    props = bpy.types.Material.bl_rna.properties["etendue"].fixed_type.properties
    assert [item.identifier for item in props["library_metal"].enum_items] == list(optical_data.METALS)
    assert [item.identifier for item in props["library_glass"].enum_items] == list(optical_data.GLASSES)
    metal = emission_material("Gold", 2.0)
    metal.etendue.surface, metal.etendue.library_metal, metal.etendue.roughness = "LIBRARY_METAL", "Au", 0.2
    material, warnings = convert(metal)
    n, k = optical_data.metal("Au")
    assert type(material.bsdf) is et.Conductor and material.bsdf.alpha == pytest.approx(0.04) and warnings == []
    assert material.bsdf.n(550.0) == n(550.0) and material.bsdf.k(550.0) == k(550.0)
    assert material.emission.value == pytest.approx(2.0 / 400)

    glass = principled("Crown")
    glass.etendue.surface, glass.etendue.library_glass = "LIBRARY_GLASS", "N-BK7"
    for name in ("Lens1", "Lens2"):
        mesh_object(name, *TRI, material=glass)
    translation = tr.translate(depsgraph())
    [lenses] = translation.scene.instances  # two placements of one triangle with one material
    dielectric = lenses.material.bsdf
    index = optical_data.glass("N-BK7")
    assert type(dielectric) is et.Dielectric and dielectric.alpha == 0.0
    assert index_of(dielectric) == index(587.6) == pytest.approx(1.517, abs=1e-3)
    assert index_of(dielectric, 450.0) == index(450.0) > index(587.6)
    assert translation.warnings == []

    table = principled("Table")
    table.etendue.surface, table.etendue.index_table = "TABULATED", "700:0.3:4, 400 : 0.2 : 3"
    conductor = convert(table)[0].bsdf
    assert type(conductor) is et.Conductor
    assert conductor.n(550.0) == pytest.approx(0.25) and conductor.k(550.0) == pytest.approx(3.5)
    conductor.bind(Binning(et.Band(400.0, 700.0, 3)))
    with pytest.raises(ValueError, match="'Table'"):
        conductor.bind(Binning(BAND))


@pytest.mark.parametrize("table", ["", "400:1:2", "400:1, 500:2", "400:0:1, 500:1:1", "400:1:-1, 500:1:1"])
def test_bad_index_tables_raise_naming_the_material(scene, table):
    """A TABULATED surface needs at least two 'nm:n:k' triples with n > 0 and k >= 0."""
    mat = principled("Bad metal")
    mat.etendue.surface, mat.etendue.index_table = "TABULATED", table
    with pytest.raises(ValueError, match="Bad metal"):
        convert(mat)


def test_one_warning_per_material_and_unsupported_node(scene):
    """A Principled material shared by three objects, one Noise Texture feeding its Base Color and
    Roughness, a Color Ramp its Metallic, Coat and Sheen set: three warnings (the noise listing both
    inputs, the ramp, the untraced sheen with its measured size; the coat is traced). A second material
    mixing a Diffuse (its colour fed by its own Noise Texture) with an Add of one Toon BSDF twice, the Fac fed by a Fresnel node: three more
    (noise, Toon once, Fresnel). Nothing is repeated."""
    painted, tree = bare_material("Painted")
    shader = add_node(tree, "ShaderNodeBsdfPrincipled", **{"Coat Weight": 0.3, "Sheen Weight": 0.2})
    to_surface(tree, shader)
    noise, ramp = add_node(tree, "ShaderNodeTexNoise"), add_node(tree, "ShaderNodeValToRGB")
    tree.links.new(noise.outputs["Color"], shader.inputs["Base Color"])
    tree.links.new(noise.outputs["Fac"], shader.inputs["Roughness"])
    tree.links.new(ramp.outputs["Color"], shader.inputs["Metallic"])
    for i in range(3):
        mesh_object(f"Painted{i}", *TRI, material=painted)
    mixed, tree = bare_material("Mixed")
    diffuse, toon = add_node(tree, "ShaderNodeBsdfDiffuse"), add_node(tree, "ShaderNodeBsdfToon")
    noise = add_node(tree, "ShaderNodeTexNoise")
    tree.links.new(noise.outputs["Color"], diffuse.inputs["Color"])
    add, mix = add_node(tree, "ShaderNodeAddShader"), add_node(tree, "ShaderNodeMixShader")
    for socket in add.inputs[0:2]:
        tree.links.new(toon.outputs[0], socket)
    tree.links.new(diffuse.outputs[0], mix.inputs[1])
    tree.links.new(add.outputs[0], mix.inputs[2])
    tree.links.new(add_node(tree, "ShaderNodeFresnel").outputs[0], mix.inputs["Fac"])
    to_surface(tree, mix)
    mesh_object("Mixed", *TRI, material=mixed)
    warnings = tr.translate(depsgraph()).warnings
    assert len(warnings) == len(set(warnings)) == 6, warnings

    def one(*parts):
        return sum(all(p in w for p in parts) for w in warnings) == 1

    assert one("'Painted'", "'Noise Texture'", "'Base Color'", "'Roughness'")
    assert one("'Painted'", "'Color Ramp'", "'Metallic'")
    assert one("'Painted'", "Sheen Weight 0.2", "not traced", "-13 % to +12 %")  # the coat is traced
    assert one("'Mixed'", "'Noise Texture'", "input 'Color' of 'Diffuse BSDF'")
    assert one("'Mixed'", "'Toon BSDF'", "Lambertian grey")
    assert one("'Mixed'", "'Fresnel'", "of 'Mix Shader'")  # the Fac input is named 'Factor' in 5.x


# ----------------------------------------------------------------------------------------------------
# Objects: shapes, targets, visibility, degenerate meshes, observers


def test_shape_overrides_and_light_target(scene):
    """A 2 x 1 x 0.5 box centred at local (1, 0, 0), object at (0, 0, 3) scaled by 2: SPHERE -> radius
    1 (half the largest local dimension) x 2 at world (2, 0, 3); DISK -> radius 1; RECTANGLE -> 2 x 1.
    light_target NO / YES / AUTO -> target False / True / (emits: True)."""
    verts = [(x, y, z) for x in (0, 2) for y in (-0.5, 0.5) for z in (-0.25, 0.25)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    obj = mesh_object("Box", verts, faces, location=(0, 0, 3), material=emission_material("E", 1.0))
    obj.scale = (2, 2, 2)
    expected = {"SPHERE": (et.Sphere, "radius", 1.0), "DISK": (et.Disk, "radius", 1.0),
                "RECTANGLE": (et.Rectangle, "width", 2.0)}
    for shape, (cls, attr, value) in expected.items():
        obj.etendue.shape = shape
        for target, flag in (("NO", False), ("YES", True), ("AUTO", True)):
            obj.etendue.light_target = target
            [prim] = tr.translate(depsgraph()).scene.primitives
            assert isinstance(prim.shape, cls) and getattr(prim.shape, attr) == pytest.approx(value)
            np.testing.assert_allclose(prim.transform.origin, (2.0, 0.0, 3.0), atol=1e-12)
            assert prim.transform.max_scale == pytest.approx(2.0)
            assert prim.target is flag
    assert prim.shape.height == pytest.approx(1.0)


def test_hidden_excluded_degenerate_and_faceless_objects(scene):
    """hide_render objects, objects in an excluded collection or in a hide_render collection are
    skipped; a mesh whose only face has zero area is skipped with a warning naming it; a mesh with
    vertices and edges but no faces is skipped silently. Only 'Kept' remains."""
    tri = ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
    mesh_object("Kept", *tri)
    mesh_object("Hidden", *tri).hide_render = True
    excluded = bpy.data.collections.new("Excluded")
    scene.collection.children.link(excluded)
    mesh_object("InExcluded", *tri, collection=excluded)
    bpy.context.view_layer.layer_collection.children["Excluded"].exclude = True
    unrendered = bpy.data.collections.new("Unrendered")
    scene.collection.children.link(unrendered)
    unrendered.hide_render = True
    mesh_object("InUnrendered", *tri, collection=unrendered)
    mesh_object("Flat", [(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)])
    wire = bpy.data.meshes.new("Wire")
    wire.from_pydata([(0, 0, 0), (1, 0, 0)], [(0, 1)], [])
    scene.collection.objects.link(bpy.data.objects.new("Wire", wire))
    translation = tr.translate(depsgraph())
    assert [p.name for p in translation.scene.primitives] == ["Kept"]
    assert translation.warnings == ["object 'Flat': degenerate mesh (no triangle of non-zero area): skipped"]


def test_observers_and_camera_in_a_render_depsgraph(scene):
    """Inside a RenderEngine.render (RENDER depsgraph) a hide_render object is absent, the observer empty
    is listed as (name, object, matrix_world) and is not geometry, the camera is the evaluated
    scene camera, and metres_per_unit is scale_length. From a reused VIEWPORT depsgraph the entry's
    ``settings`` are the current ones (read from the original object, not the stale evaluated copy)."""
    result = {}

    class Probe(bpy.types.RenderEngine):
        bl_idname = "ETENDUE_TEST_TRANSLATE_PROBE"
        bl_label = "Translate probe"

        def render(self, dg):
            # The RENDER depsgraph and its evaluated objects die with this call: keep plain values only.
            try:
                t = tr.translate(dg)
                result.update(
                    mode=dg.mode, primitives=[p.name for p in t.scene.primitives], warnings=list(t.warnings),
                    observers=[(name, obj.etendue.observer.kind, obj.is_evaluated) for name, obj, _ in t.observers],
                    matrix=np.array(t.observers[0].matrix_world), origin=t.observers[0].transform(0.25).origin,
                    camera=(t.camera.name, t.camera.is_evaluated) if t.camera is not None else None,
                    metres_per_unit=t.metres_per_unit)
            except Exception as error:  # render() swallows exceptions: hand them to the test
                result["error"] = error

    tri = ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
    mesh_object("Kept", *tri)
    mesh_object("Hidden", *tri).hide_render = True
    fibre = empty("Fibre", location=(1.0, 2.0, 3.0))
    fibre.etendue.observer.kind = "FIBRE"
    camera = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    scene.unit_settings.scale_length = 0.25
    scene.render.resolution_x = scene.render.resolution_y = 4
    depsgraph()  # evaluate once: a later Python edit of Étendue properties does not re-tag the object
    fibre.etendue.observer.radius = 0.004
    viewport = tr.translate(depsgraph())
    assert viewport.observers[0].settings.radius == pytest.approx(0.004)
    bpy.utils.register_class(Probe)
    try:
        scene.render.engine = Probe.bl_idname
        bpy.ops.render.render()
    finally:
        bpy.utils.unregister_class(Probe)
    assert "error" not in result, result.get("error")
    assert result["mode"] == "RENDER"
    assert result["primitives"] == ["Kept"] and result["warnings"] == []
    assert result["observers"] == [("Fibre", "FIBRE", True)]
    np.testing.assert_allclose(result["matrix"][:3, 3], (1.0, 2.0, 3.0))
    np.testing.assert_allclose(result["origin"], (0.25, 0.5, 0.75))
    assert result["camera"] == ("Cam", True)
    assert result["metres_per_unit"] == 0.25


# ----------------------------------------------------------------------------------------------------
# Volumes: the Volume output of materials and worlds -> engine media (coefficients per BU / scale_length)

WAVELENGTHS = np.linspace(380.0, 780.0, 81)


def to_volume(tree, node):
    tree.links.new(node.outputs[0], tree.nodes["Material Output"].inputs["Volume"])


def volume_material(name, idname, **inputs):
    """A material whose Volume (nothing on Surface) is one ``idname`` node: (material, node)."""
    mat, tree = bare_material(name)
    node = add_node(tree, idname, **inputs)
    to_volume(tree, node)
    return mat, node


def held(node, name):
    """A node input as Blender holds it (float32): a float, or a colour's (r, g, b) array."""
    stored_value = node.inputs[name].default_value
    return np.array(tuple(stored_value)[:3]) if hasattr(stored_value, "__len__") else stored_value


def interior_of(mat, metres_per_unit):
    """(interior medium, warnings) of a material converted at ``metres_per_unit``."""
    warnings = []
    material = surfaces.convert_material(mat, warnings.append, metres_per_unit)
    assert material.is_null and material.bsdf is None and material.emission is None
    return material.interior, warnings


def same_spectrum(spectrum, expected, rtol=1e-6):
    np.testing.assert_allclose(spectrum(WAVELENGTHS), expected(WAVELENGTHS), rtol=rtol, atol=0.0)


S_VOL = 0.25  # scale_length of the coefficient tests: per BU / 0.25 = per metre


def test_volume_absorption_scatter_and_emission_coefficients(scene):
    """Volume Absorption (colour c, density d): sigma_a = d (1 - c) / s, the colour spectrum of 1 - c
    (reflectance()) scaled; Volume Scatter (c, d, anisotropy 0.3): sigma_s = d c / s, g = 0.3, no
    absorption; Emission on Volume (strength S, colour c): epsilon = spectral(S, c) / s, W/m^3/sr/nm.
    Greys give constant spectra. s = scale_length = 0.25; no warnings."""
    absorbing, node = volume_material("Absorbing", "ShaderNodeVolumeAbsorption", Color=(0.2, 0.5, 0.9, 1.0),
                                      Density=3.0)
    medium, warnings = interior_of(absorbing, S_VOL)
    assert warnings == []
    same_spectrum(medium.absorption, units.reflectance(1.0 - held(node, "Color")).scaled(3.0 / S_VOL))
    assert medium.scattering.is_constant and medium.scattering.value == 0.0 and medium.emission is None

    scattering, node = volume_material("Scattering", "ShaderNodeVolumeScatter", Color=(0.6, 0.6, 0.6, 1.0),
                                       Density=2.0, Anisotropy=0.3)
    medium, warnings = interior_of(scattering, S_VOL)
    assert warnings == []
    assert medium.scattering.is_constant and medium.scattering.value == pytest.approx(2.0 * 0.6 / S_VOL, rel=1e-7)
    assert medium.g == pytest.approx(0.3, rel=1e-7) and medium.absorption.value == 0.0

    glowing, node = volume_material("Glowing", "ShaderNodeEmission", Color=(1.0, 0.5, 0.25, 1.0), Strength=5.0)
    medium, warnings = interior_of(glowing, S_VOL)
    assert warnings == [] and medium.emission_grid is None
    same_spectrum(medium.emission, units.spectral(5.0 / S_VOL, held(node, "Color")))
    np.testing.assert_allclose(rgb(medium.emission) * S_VOL, 5.0 * held(node, "Color"), rtol=2e-3)


def test_principled_volume_coefficients_and_blackbody(scene):
    """Principled Volume, as Cycles' svm_node_principled_volume (density d, colour c, absorption colour
    a): sigma_s = d c, sigma_a = d (1 - c)(1 - sqrt a), g = anisotropy; emission strength E x emission
    colour, plus blackbody intensity b at T: Cycles' radiance 1e-6 sigma_SB / pi ((1 - b) + b T^4) with
    Planck's shape, integrating to it over 380-780 nm; all per BU / s. A zero temperature emits nothing
    (warned). Cycles' numbers: d = 2, c = 0.6, a = 0.25 -> sigma_s = 1.2, sigma_a = 0.4."""
    mat, node = volume_material("Smoke", "ShaderNodeVolumePrincipled", Color=(0.6, 0.6, 0.6, 1.0), Density=2.0,
                                Anisotropy=-0.4, **{"Absorption Color": (0.25, 0.25, 0.25, 1.0),
                                                    "Emission Strength": 3.0, "Blackbody Intensity": 0.5,
                                                    "Temperature": 1500.0})
    medium, warnings = interior_of(mat, S_VOL)
    assert warnings == []
    assert medium.scattering.value == pytest.approx(1.2 / S_VOL, rel=1e-7)
    assert medium.absorption.value == pytest.approx(0.4 / S_VOL, rel=1e-7)
    assert medium.g == pytest.approx(-0.4, rel=1e-7)
    b, T = 0.5, 1500.0
    blackbody = 5.670373e-8 * 1e-6 / math.pi * ((1.0 - b) + b * T**4)  # W/m^2/sr per BU (Cycles)
    planck = et.BlackbodySpectrum(T)
    expected = lambda nm: (3.0 / 400.0 + blackbody * planck(nm) / planck.integral(380.0, 780.0)) / S_VOL  # noqa: E731
    np.testing.assert_allclose(medium.emission(WAVELENGTHS), expected(WAVELENGTHS), rtol=1e-9)
    assert medium.emission.integral(380.0, 780.0) == pytest.approx((3.0 + blackbody) / S_VOL, rel=1e-9)
    node.inputs["Temperature"].default_value = 0.0
    medium, warnings = interior_of(mat, S_VOL)
    assert medium.emission.integral(380.0, 780.0) == pytest.approx(3.0 / S_VOL, rel=1e-9)
    assert len(warnings) == 1 and "no blackbody emission" in warnings[0] and "'Smoke'" in warnings[0]


def test_add_and_mix_of_volume_shaders(scene):
    """Add: coefficients and emission add. Mix (Fac f): (1 - f) first + f second. The HG g of a sum is the
    mean of the g's weighted by scattering coefficient. Add(Mix 0.25 of [Scatter A (density 2, g 0.6),
    Add(Absorption (density 1, colour 0.5), Emission (strength 4))], Scatter B (density 0.25, g -0.5)),
    colours 0.8: sigma_s = 0.75 x 2 x 0.8 + 0.25 x 0.8 = 1.4, sigma_a = 0.25 x 0.5, epsilon = 0.25 x 4 / 400
    per nm, g = (1.2 x 0.6 - 0.2 x 0.5) / 1.4; scale_length 1."""
    mat, tree = bare_material("Blend")
    scatter_a = add_node(tree, "ShaderNodeVolumeScatter", Density=2.0, Anisotropy=0.6)
    scatter_b = add_node(tree, "ShaderNodeVolumeScatter", Density=0.25, Anisotropy=-0.5)
    absorb = add_node(tree, "ShaderNodeVolumeAbsorption", Color=(0.5, 0.5, 0.5, 1.0), Density=1.0)
    glow = add_node(tree, "ShaderNodeEmission", Strength=4.0)
    inner, outer = add_node(tree, "ShaderNodeAddShader"), add_node(tree, "ShaderNodeAddShader")
    mix = add_node(tree, "ShaderNodeMixShader", Fac=0.25)
    for source, socket in ((absorb, inner.inputs[0]), (glow, inner.inputs[1]), (scatter_a, mix.inputs[1]),
                           (inner, mix.inputs[2]), (mix, outer.inputs[0]), (scatter_b, outer.inputs[1])):
        tree.links.new(source.outputs[0], socket)
    to_volume(tree, outer)
    medium, warnings = interior_of(mat, 1.0)
    assert warnings == []
    s_a, s_b = 0.75 * 2.0 * held(scatter_a, "Color")[0], 0.25 * held(scatter_b, "Color")[0]
    assert s_a + s_b == pytest.approx(1.4, rel=1e-7)
    assert medium.scattering.value == pytest.approx(s_a + s_b, rel=1e-12)
    assert medium.absorption.value == pytest.approx(0.25 * 0.5, rel=1e-12)
    assert medium.emission.value == pytest.approx(0.25 * 4.0 / 400.0, rel=1e-12)
    assert medium.g == pytest.approx((s_a * held(scatter_a, "Anisotropy") + s_b * held(scatter_b, "Anisotropy"))
                                     / (s_a + s_b), rel=1e-12)


def test_volume_coefficients_phase_functions_and_unsupported_volume_nodes(scene):
    """Volume Coefficients: the given absorption / scattering / emission coefficients per channel. A
    non-HG phase function (Rayleigh, Draine) is traced as HG of the node's anisotropy with one warning
    each; a Noise Texture feeding a Density is warned once per material (default value traced); a
    Diffuse BSDF linked to Volume is traced as clear with a warning naming it."""
    mat, node = volume_material("Coefficients", "ShaderNodeVolumeCoefficients",
                                **{"Absorption Coefficients": (1.0, 2.0, 3.0), "Scatter Coefficients": (0.5, 0.5, 0.5),
                                   "Emission Coefficients": (4.0, 4.0, 4.0), "Anisotropy": 0.2})
    node.phase = "DRAINE"
    medium, warnings = interior_of(mat, 0.5)
    same_spectrum(medium.absorption, units.reflectance((1 / 3, 2 / 3, 1.0)).scaled(3.0 / 0.5))
    assert medium.scattering.value == 1.0 and medium.emission.value == pytest.approx(8.0 / 400.0)
    assert medium.g == pytest.approx(0.2, rel=1e-7)
    assert len(warnings) == 1 and "Draine phase function traced as Henyey-Greenstein of anisotropy 0.2" in warnings[0]

    mat, tree = bare_material("Textured")
    scatter = add_node(tree, "ShaderNodeVolumeScatter", Density=1.5)
    scatter.phase = "RAYLEIGH"
    noise = add_node(tree, "ShaderNodeTexNoise")
    tree.links.new(noise.outputs["Fac"], scatter.inputs["Density"])
    add = add_node(tree, "ShaderNodeAddShader")
    tree.links.new(scatter.outputs[0], add.inputs[0])
    tree.links.new(add_node(tree, "ShaderNodeBsdfDiffuse").outputs[0], add.inputs[1])
    to_volume(tree, add)
    medium, warnings = interior_of(mat, 1.0)
    assert medium.scattering.value == pytest.approx(1.5 * 0.8, rel=1e-7)
    assert len(warnings) == 3, warnings
    assert sum("Rayleigh phase function" in w for w in warnings) == 1
    assert sum("'Noise Texture'" in w and "input 'Density' of 'Volume Scatter'" in w for w in warnings) == 1
    assert sum("'Diffuse BSDF'" in w and "traced as clear" in w for w in warnings) == 1


def test_volume_only_material_is_an_index_matched_boundary(scene):
    """A material with a Volume and nothing on Surface is crossed unchanged (Cycles: a transparent
    boundary): Material(bsdf=None, interior=medium) with no 'black' warning, and the object's primitive
    carries it. With an Emission on Surface the surface is opaque: its volume is dropped with a warning."""
    mat, _ = volume_material("Fog", "ShaderNodeVolumeAbsorption")
    mesh_object("Fog", *TRI, material=mat)
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    [primitive] = translation.scene.primitives
    assert primitive.material.is_null and primitive.material.interior is not None
    glowing, _ = volume_material("Lit fog", "ShaderNodeVolumeAbsorption")
    to_surface(glowing.node_tree, add_node(glowing.node_tree, "ShaderNodeEmission"))
    material, warnings = convert(glowing)
    assert material.interior is None and material.emission is not None
    assert warnings == ["material 'Lit fog': its surface has no BSDF (opaque, as in Cycles): the volume inside "
                        "is not traced"]


def test_principled_glass_with_a_volume_holds_the_medium(scene):
    """Principled glass on Surface and Volume Absorption on Volume: a Dielectric(1.5) bounding the medium
    (Material(bsdf=Dielectric, interior=medium)), sigma_a = d (1 - c) / s at scale_length 0.5."""
    glass = principled("Tinted glass", **{"Transmission Weight": 1.0, "Roughness": 0.0,
                                          "Base Color": (1.0, 1.0, 1.0, 1.0)})
    absorb = add_node(glass.node_tree, "ShaderNodeVolumeAbsorption", Color=(0.25, 0.25, 0.25, 1.0), Density=2.0)
    to_volume(glass.node_tree, absorb)
    bpy.context.scene.unit_settings.scale_length = 0.5
    shape_object("Ball", "SPHERE", 0.25, (0.0, 0.0, 0.0), glass)
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    [primitive] = translation.scene.primitives
    material = primitive.material
    assert type(material.bsdf) is et.Dielectric and index_of(material.bsdf) == 1.5 and not material.is_null
    assert material.interior.absorption.value == pytest.approx(2.0 * 0.75 / 0.5)


def test_world_volume_is_the_scene_medium(scene):
    """A Volume Scatter on the World output's Volume is Scene.medium (per BU / scale_length); an emitting
    world volume without extinction in some channel would have infinite radiance: its emission is
    dropped with a warning."""
    world = bpy.data.worlds.new("Hazy")
    scene.world = world
    tree = nodes_of(world)
    scatter = add_node(tree, "ShaderNodeVolumeScatter", Density=0.01, Anisotropy=0.7)
    tree.links.new(scatter.outputs[0], tree.nodes["World Output"].inputs["Volume"])
    scene.unit_settings.scale_length = 2.0
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    medium = translation.scene.medium
    assert medium.scattering.value == pytest.approx(0.01 * 0.8 / 2.0, rel=1e-6) and medium.g == pytest.approx(0.7)
    glow = add_node(tree, "ShaderNodeEmission")
    tree.links.new(glow.outputs[0], tree.nodes["World Output"].inputs["Volume"])
    translation = tr.translate(depsgraph())
    assert translation.scene.medium.emission is None
    assert len(translation.warnings) == 1 and "infinite" in translation.warnings[0]


# An absorbing box between a lamp and a fibre, built in Blender and with the engine's API.
BOX_CORNERS = [(x, y, z) for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (0.5, 1.0)]
BOX_TRIANGLES = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
                 (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]  # normals out


def test_absorbing_box_reading_equals_the_engine_scene_and_beer_lambert(scene):
    """A 2 x 2 x 0.5 m box (12 triangles, normals out) with Volume Absorption (colour 0.5, density 2:
    sigma = 1 /m) between a 2 m square Emission lamp (1 W/m^2/sr/nm) at z = 0 and a FIBRE observer (radius
    0.5 mm, 5 deg, uniform cone) at z = 1.5 looking down: the reading equals bit for bit (same seed) that of
    the same scene built with the engine's API (TriangleMesh, Material(interior=Medium(absorption=1))), and
    matches P = L pi r^2 2 pi int_0^theta exp(-sigma l / cos t) cos t sin t dt (l = 0.5 m; ~exp(-0.5) of the
    clear reading) within 4 sigma."""
    shape_object("Lamp", "RECTANGLE", 1.0, (0.0, 0.0, 0.0), emission_material("Glow", 400.0))
    fog, _ = volume_material("Fog", "ShaderNodeVolumeAbsorption", Color=(0.5, 0.5, 0.5, 1.0), Density=2.0)
    mesh_object("Fog box", BOX_CORNERS, BOX_TRIANGLES, material=fog)
    fibre = empty("Fibre", location=(0.0, 0.0, 1.5))
    settings = fibre.etendue.observer
    settings.kind, settings.sampling = "FIBRE", "CONE"
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    built = et.Scene()
    built.add_primitive(et.Primitive(et.Rectangle(2.0, 2.0), et.Material(emission=1.0, two_sided=True),
                                     et.translate(0.0, 0.0, 0.0)))
    box = et.TriangleMesh(np.array(BOX_CORNERS), np.array(BOX_TRIANGLES))
    built.add_primitive(et.Primitive(box, et.Material(two_sided=True, interior=Medium(absorption=1.0)),
                                     et.translate(0.0, 0.0, 0.0)))
    got, expected = reading_of(translation.scene, translation, BAND), reading_of(built, translation, BAND)
    assert "participating media" in got.effects
    assert (got.power_W, got.power_error_W) == (expected.power_W, expected.power_error_W)
    radius, theta = settings.radius, settings.acceptance_angle
    cone, _ = integrate.quad(lambda t: math.exp(-0.5 / math.cos(t)) * math.cos(t) * math.sin(t), 0.0, theta)
    within_sigma(got, 400.0 * math.pi * radius**2 * 2.0 * math.pi * cone)
    assert got.power_W / (400.0 * math.pi * radius**2 * math.pi * math.sin(theta) ** 2) == pytest.approx(
        math.exp(-0.5), rel=2e-3)


# OpenVDB volume objects: a tiny .vdb written with Blender's bundled openvdb module

def write_vdb(path, grids, voxel_size=0.25, offset=(0.5, 0.0, -1.0)):
    """Write float grids {name: (values (nx, ny, nz), lowest index ijk)} with one linear transform."""
    vdb = volume_files.bundled_openvdb()
    written = []
    for name, (values, lowest) in grids.items():
        grid = vdb.FloatGrid()
        grid.name = name
        grid.copyFromArray(np.asarray(values, dtype=np.float32), ijk=lowest)
        transform = vdb.createLinearTransform(voxelSize=voxel_size)
        transform.postTranslate(offset)
        grid.transform = transform
        written.append(grid)
    vdb.write(str(path), grids=written)
    return str(path)


def volume_object(name, path, material, location=(1.0, 2.0, 3.0), scale=2.0):
    data = bpy.data.volumes.new(name)
    data.filepath = path
    data.materials.append(material)
    obj = bpy.data.objects.new(name, data)
    obj.location, obj.scale = location, (scale, scale, scale)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def attribute_into(tree, node, input_name, grid_name):
    attribute = tree.nodes.new("ShaderNodeAttribute")
    attribute.attribute_name = grid_name
    tree.links.new(attribute.outputs["Fac"], node.inputs[input_name])


FLAME = np.arange(1.0, 25.0).reshape(2, 3, 4)  # every voxel active (non-zero), known values
FLAME_LOW = (-1, 2, 0)


def test_openvdb_is_importable_after_exposing_bundled_modules():
    """Both bpy wheels ship openvdb in bpy/<X.Y>/python/.../site-packages; importable once exposed."""
    vdb = volume_files.bundled_openvdb()
    assert vdb is not None and vdb.LIBRARY_VERSION >= (12, 0, 0)


def test_vdb_emission_grid_values_and_box(scene, tmp_path):
    """A Volume object (file-backed .vdb: grid 'flame' of 2 x 3 x 4 voxels, lowest index (-1, 2, 0), voxel
    0.25 BU, offset (0.5, 0, -1)) at (1, 2, 3) scaled by 2, scale_length 0.25, whose Principled Volume
    (density 0) takes Emission Strength from an Attribute node reading 'flame': one index-matched box
    primitive whose medium has emission_grid values = the file's values and the world box
    s M (index box +- half a voxel) (Blender's VolumeGrid.matrix_object as index -> object), and
    emission spectral(1, white) x Cycles' object-space density 1/2 / s per unit of the grid. A Glass on
    Surface makes the box a Dielectric around the medium."""
    path = write_vdb(tmp_path / "flame.vdb", {"flame": (FLAME, FLAME_LOW)})
    mat, node = volume_material("Fire", "ShaderNodeVolumePrincipled", Density=0.0)
    attribute_into(mat.node_tree, node, "Emission Strength", "flame")
    obj = volume_object("Fire", path, mat)
    scene.unit_settings.scale_length = 0.25
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    [primitive] = translation.scene.primitives
    assert primitive.name == "Fire" and primitive.material.is_null
    medium = primitive.material.interior
    grid = medium.emission_grid
    np.testing.assert_array_equal(grid.values, FLAME)
    evaluated = obj.evaluated_get(depsgraph())
    index_to_world = 0.25 * np.array(evaluated.matrix_world) @ np.array(evaluated.data.grids["flame"].matrix_object)
    low, high = (index_to_world @ np.append(np.add(FLAME_LOW, d) + h, 1.0) for d, h in ((0, -0.5), ((1, 2, 3), 0.5)))
    np.testing.assert_allclose(grid.lower, low[:3], rtol=1e-12)
    np.testing.assert_allclose(grid.upper, high[:3], rtol=1e-12)
    np.testing.assert_allclose(grid.upper - grid.lower, 0.25 * 2.0 * 0.25 * np.array([2, 3, 4]), rtol=1e-12)
    assert medium.emission.value == pytest.approx(1.0 / 400.0 * 0.5 / 0.25)
    vertices = primitive.shape.vertices + primitive.shape.centre + primitive.transform.origin
    np.testing.assert_allclose(vertices.min(axis=0), grid.lower, rtol=1e-12)
    np.testing.assert_allclose(vertices.max(axis=0), grid.upper, rtol=1e-12)
    assert medium.absorption.value == 0.0 and medium.scattering.value == 0.0
    to_surface(mat.node_tree, add_node(mat.node_tree, "ShaderNodeBsdfGlass", IOR=1.25))
    [primitive] = tr.translate(depsgraph()).scene.primitives  # Cycles shades the volume's bounds with it
    assert type(primitive.material.bsdf) is et.Dielectric and primitive.material.interior.emission_grid is not None


@pytest.mark.parametrize("mirror", [1.0, -1.0])
def test_vdb_emission_read_along_a_voxel_row(scene, tmp_path, mirror):
    """A fibre (tiny radius and acceptance) looking down the voxel column (1, 2, *) of the flame grid (unit
    voxels at the origin, scale_length 1, emission strength = the grid) reads the line integral of the
    emission, sum of the column's values x 1 BU (W/m^2/sr over 380-780 nm): the engine integrates voxel
    emission exactly, so the translated grid is placed where Blender puts it; also with the object
    mirrored in x (scale -1: the column at x = -1, the grid flipped)."""
    path = write_vdb(tmp_path / "flame.vdb", {"flame": (FLAME, (0, 0, 0))}, voxel_size=1.0, offset=(0.0, 0.0, 0.0))
    mat, node = volume_material("Fire", "ShaderNodeVolumePrincipled", Density=0.0)
    attribute_into(mat.node_tree, node, "Emission Strength", "flame")
    volume_object("Fire", path, mat, location=(0.0, 0.0, 0.0), scale=1.0).scale = (mirror, 1.0, 1.0)
    translation = tr.translate(depsgraph())
    assert translation.warnings == []
    fibre = et.Fibre(1e-4, 1e-4, transform=et.translate(mirror, 2.0, 10.0))
    reading = et.observe(translation.scene, fibre, 200, band=BAND, seed=1)
    assert reading.radiance_W_m2_sr == pytest.approx(FLAME[1, 2, :].sum(), rel=1e-6)


def test_vdb_density_and_temperature_grids(scene, tmp_path):
    """Principled Volume on a VDB with grids 'density' (2 x 2 x 2 of 0.5 and 1.5, index from (0, 0, 0)) and
    'temperature' (the flame values): its Density Attribute 'density' scales the (homogeneous) density by
    the grid mean 1 (warned), its Temperature Attribute 'temperature' gives T(x) = Temperature x grid with
    Blackbody Intensity 1: emission grid (T / T_ref)^4, T_ref the T^4-weighted mean (warned), spectrum
    Planck(T_ref) integrating to 1e-6 sigma/pi T_ref^4 over 380-780 nm; the box is the union of both
    grids' boxes. World-space volume (render.space WORLD): no density factor; scale_length 1."""
    density = np.array([0.5, 1.5] * 4).reshape(2, 2, 2)
    path = write_vdb(tmp_path / "fire.vdb", {"density": (density, (0, 0, 0)), "temperature": (FLAME, FLAME_LOW)})
    mat, node = volume_material("Fire", "ShaderNodeVolumePrincipled", Density=2.0, Color=(0.5, 0.5, 0.5, 1.0),
                                **{"Blackbody Intensity": 1.0, "Temperature": 100.0})
    obj = volume_object("Fire", path, mat, location=(0.0, 0.0, 0.0), scale=1.0)
    obj.data.render.space = "WORLD"
    translation = tr.translate(depsgraph())
    assert len(translation.warnings) == 2, translation.warnings
    assert sum("grid 'density'" in w and "mean 1" in w for w in translation.warnings) == 1
    [primitive] = translation.scene.primitives
    medium = primitive.material.interior
    assert medium.scattering.value == pytest.approx(2.0 * 0.5 * 1.0) and medium.absorption.value == pytest.approx(1.0)
    kelvin = 100.0 * FLAME
    reference = (kelvin**5).sum() / (kelvin**4).sum()
    assert sum(f"{reference:.0f} K" in w for w in translation.warnings) == 1
    np.testing.assert_allclose(medium.emission_grid.values, (kelvin / reference) ** 4, rtol=1e-12)
    radiance = 5.670373e-8 * 1e-6 / math.pi * reference**4
    assert medium.emission.integral(380.0, 780.0) == pytest.approx(radiance, rel=1e-9)
    same_spectrum(medium.emission, et.BlackbodySpectrum(reference).scaled(
        radiance / et.BlackbodySpectrum(reference).integral(380.0, 780.0)), rtol=1e-12)
    # Index boxes: density [-0.5, 1.5]^3, temperature [-1.5, 0.5] x [1.5, 4.5] x [-0.5, 3.5]; voxel 0.25 + offset.
    vertices = primitive.shape.vertices + primitive.shape.centre + primitive.transform.origin
    np.testing.assert_allclose(vertices.min(axis=0), 0.25 * np.array([-1.5, -0.5, -0.5]) + (0.5, 0.0, -1.0))
    np.testing.assert_allclose(vertices.max(axis=0), 0.25 * np.array([1.5, 4.5, 3.5]) + (0.5, 0.0, -1.0))


def test_volume_objects_that_cannot_be_traced_are_skipped_with_a_warning(scene, tmp_path, monkeypatch):
    """Skipped with warnings naming the object: a rotated VDB volume (a voxel grid is axis-aligned), a
    material reading no grid (Cycles renders nothing), a generated volume (Mesh to Volume: no file), an
    Attribute reading a grid the file lacks (reads 0, as in Cycles); the rotated and missing grids leave
    their materials reading no grid, which is warned too. Every VDB volume is skipped with a warning when
    the bundled openvdb module cannot be imported."""
    path = write_vdb(tmp_path / "flame.vdb", {"flame": (FLAME, FLAME_LOW)})
    fire, node = volume_material("Fire", "ShaderNodeVolumePrincipled", Density=0.0)
    attribute_into(fire.node_tree, node, "Emission Strength", "flame")
    volume_object("Rotated", path, fire).rotation_euler = (0.0, 0.0, 0.3)
    plain, _ = volume_material("Plain", "ShaderNodeVolumeAbsorption")
    volume_object("Plain", path, plain)
    missing, node = volume_material("Missing", "ShaderNodeVolumePrincipled", Density=0.0)
    attribute_into(missing.node_tree, node, "Emission Strength", "smoke")
    volume_object("Missing", path, missing)
    generated = volume_object("Generated", "", fire)
    generated.modifiers.new("Mesh", "MESH_TO_VOLUME").object = mesh_object("Source", *TRI)
    translation = tr.translate(depsgraph())
    assert [p.name for p in translation.scene.primitives] == ["Source"]
    warnings = translation.warnings

    def one(*parts):
        return sum(all(p in w for p in parts) for w in warnings) == 1

    assert len(warnings) == 6, "\n".join(warnings)
    assert one("volume 'Rotated'", "grid 'flame' is not aligned with the world axes")
    assert one("volume 'Plain'", "reads no grid", "Cycles then renders nothing")
    assert one("volume 'Missing'", "grid 'smoke' cannot be read (no such grid")
    assert sum("reads no grid" in w for w in warnings) == 3  # Rotated and Missing are left with none either
    assert one("volume 'Generated'", "generated volumes", "not supported")
    monkeypatch.setattr(volume_files, "bundled_openvdb", lambda: None)
    warnings = tr.translate(depsgraph()).warnings
    assert sum("openvdb module bundled with Blender cannot be imported" in w for w in warnings) == 3
