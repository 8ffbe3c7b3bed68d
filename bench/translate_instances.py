"""The add-on's translation of 10,000 instanced cubes: ``python -m bench.translate_instances`` (bpy).

Three ways Blender instances one mesh: geometry nodes (Instance on Points over a 100 x 100 grid),
10,000 linked duplicates (objects sharing one mesh datablock), 10,000 collection instances (empties
instancing a collection of one cube). Each is translated from the VIEWPORT depsgraph: the best of three
wall times of ``translate``, the memory the translation holds and its peak (tracemalloc: Python and numpy
allocations), how many primitives and Instances groups the engine scene has, and the time to compile it
for one bin. Numbers for issue 10 item 1 (the add-on placing instances through Scene.add_instances).
"""

import gc
import sys
import time
import tracemalloc

import bpy
from etendue import engine as et
from etendue.addon import translate as tr

N = 10_000


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def cube_mesh():
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    obj = bpy.context.active_object
    return obj


def gn_scene():
    scene = reset()
    holder_mesh = bpy.data.meshes.new("Holder")
    holder = bpy.data.objects.new("Holder", holder_mesh)
    scene.collection.objects.link(holder)
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    grid = tree.nodes.new("GeometryNodeMeshGrid")
    grid.inputs["Vertices X"].default_value = 100
    grid.inputs["Vertices Y"].default_value = 100
    grid.inputs["Size X"].default_value = 300
    grid.inputs["Size Y"].default_value = 300
    cube = tree.nodes.new("GeometryNodeMeshCube")
    points = tree.nodes.new("GeometryNodeInstanceOnPoints")
    tree.links.new(grid.outputs[0], points.inputs["Points"])
    tree.links.new(cube.outputs[0], points.inputs["Instance"])
    tree.links.new(points.outputs[0], tree.nodes.new("NodeGroupOutput").inputs[0])
    holder.modifiers.new("Scatter", "NODES").node_group = tree


def duplicates_scene():
    scene = reset()
    box = cube_mesh()
    for i in range(1, N):
        dup = bpy.data.objects.new(f"Dup{i}", box.data)
        dup.location = (3.0 * (i % 100), 3.0 * (i // 100), 0.0)
        scene.collection.objects.link(dup)


def collection_scene():
    scene = reset()
    source = bpy.data.collections.new("Source")
    scene.collection.children.link(source)
    box = cube_mesh()
    scene.collection.objects.unlink(box)
    source.objects.link(box)
    bpy.context.view_layer.layer_collection.children["Source"].exclude = True
    for i in range(N):
        e = bpy.data.objects.new(f"E{i}", None)
        e.location = (3.0 * (i % 100), 3.0 * (i // 100), 0.0)
        e.instance_type, e.instance_collection = "COLLECTION", source
        scene.collection.objects.link(e)


def measure(build, label):
    build()
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    tr.translate(dg)  # warm (imports, material conversion)
    times = []
    for _ in range(3):
        gc.collect()
        t0 = time.perf_counter()
        translation = tr.translate(dg)
        times.append(time.perf_counter() - t0)
    gc.collect()
    tracemalloc.start()
    translation = tr.translate(dg)
    current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    s = translation.scene
    placements = len(s.primitives) + sum(len(g) for g in s.instances)
    meshes = len({id(p.shape) for p in s.primitives} | {id(g.shape) for g in s.instances})
    t0 = time.perf_counter()
    s.compile(et.Band(400, 700, 1))
    tc = time.perf_counter() - t0
    print(f"{label:12s} placements {placements}  primitives {len(s.primitives)}  groups {len(s.instances)}"
          f"  meshes {meshes}  translate {min(times):.3f} s (best of 3)  held {current / 1e6:.2f} MB"
          f"  peak {peak / 1e6:.2f} MB"
          f"  compile {tc:.3f} s", flush=True)


if __name__ == "__main__":
    print(bpy.app.version_string, sys.version.split()[0])
    for build, label in ((gn_scene, "geo-nodes"), (duplicates_scene, "duplicates"),
                         (collection_scene, "collection")):
        measure(build, label)
