"""Time to first pixels in F12 and the rendered viewport on a 100k-triangle scene, warm and cold:
``python -m bench.responsive [--repeats N]``.

The scene (built through ``bpy``, Blender as a Python module): a Suzanne with a level-3 subdivision
surface, a level-6 icosphere and a 100 x 100 grid floor (103,456 triangles), three coloured Principled
materials (so the render is spectral: 20 bins), an area light, Blender's default 1920 x 1080 frame at
16 samples per pixel. Each case runs in a fresh process, as a new Blender session would, and starts the
warm-up as register does with Blender's interface up (bpy as a module runs in background mode, where
register does not):

* **cold**: ``NUMBA_CACHE_DIR`` a new empty directory, F12 at once after the extension registers: the
  kernels compile (the background warm-up and the render wait for the same compilations); prints the
  compile time numba reports (``jit.COLD_START``) and the warm-up's own time.
* **warm, F12 at once**: the machine code cached (a previous run), F12 right after register, the
  warm-up still loading the kernels (F12 pressed as Blender comes up).
* **warm, after the warm-up**: as an interactive user, who presses F12 once Blender is up.

F12 is ``bpy.ops.render.render()`` through the ETENDUE engine: time from the engine's ``render`` call to
the first image written into the render result (``update_result`` follows at once), with a breakdown
(translation, the session: scene compile, the first task, building the first image) and the same again
in the same process (a second F12). The viewport is :class:`~etendue.addon.viewport.ProgressiveRender`,
the object ``view_draw`` sits on (bpy as a module has no event loop or GPU drawing): time from the
depsgraph update (translation, as ``view_update``) to the first published image, 320 x 180 pixels, and
after a view move (the same translation, a new camera and session, as ``view_draw``). Target (issue 10, item 5): first
pixels within 1 s with a warm cache.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

CASES = {"cold": ("new cache dir", False), "warm-at-once": ("warm cache, F12 at once", False),
         "warm": ("warm cache, after the warm-up", True)}
VIEW_SIZE = (320, 180)  # the viewport renders at most 320 pixels across (addon.render.VIEWPORT_PIXELS)


def _scene(bpy):
    """The 100k-triangle scene in the current (empty) Blender scene; returns its triangle count. Needs
    nothing of Étendue (:func:`_render_settings` does, after register)."""
    scene = bpy.context.scene

    def material(name, colour):
        mat = bpy.data.materials.new(name)
        if mat.node_tree is None:  # bpy 4.5 creates materials without nodes
            mat.use_nodes = True
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*colour, 1.0)
        return mat

    bpy.ops.mesh.primitive_monkey_add(location=(0, 0, 1))
    monkey = bpy.context.object
    subsurf = monkey.modifiers.new("Subdivision", "SUBSURF")
    subsurf.levels = subsurf.render_levels = 3
    monkey.data.materials.append(material("Red", (0.8, 0.2, 0.1)))
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=6, radius=0.7, location=(2, 0, 0.7))
    bpy.context.object.data.materials.append(material("Blue", (0.1, 0.3, 0.8)))
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=100, y_subdivisions=100, size=10)
    bpy.context.object.data.materials.append(material("Grey", (0.5, 0.5, 0.5)))
    bpy.ops.object.light_add(type="AREA", location=(0, 0, 5))
    bpy.context.object.data.energy, bpy.context.object.data.size = 500.0, 2.0
    bpy.ops.object.camera_add(location=(0, -6, 2.5), rotation=(1.2, 0, 0))
    scene.camera = bpy.context.object
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 1920, 1080, 100
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return sum(len(o.evaluated_get(depsgraph).data.loop_triangles) for o in scene.objects if o.type == "MESH")


def _render_settings(scene):
    scene.render.engine = "ETENDUE"
    scene.etendue.samples, scene.etendue.bins = 16, 20
    scene.etendue.time_limit = 2.0  # the first pixels are what is timed, not the whole render


class _F12Clock:
    """Times one F12: marks set by wrappers around the engine's steps, relative to its ``render`` call."""

    def __init__(self, bpy, render_module, readings):
        self.marks = {}
        engine_class = render_module.EtendueRenderEngine
        clock = self

        def wrap(owner, name, mark_before=None, mark_after=None, kind=None):
            original = getattr(owner, name)

            def wrapper(*args, **kwargs):
                # F12 runs its session on the main thread; the warm-up and the viewport run on others.
                ours = threading.current_thread() is threading.main_thread()
                if ours and mark_before and mark_before not in clock.marks:
                    clock.mark(mark_before)
                out = original(*args, **kwargs)
                if ours and mark_after and mark_after not in clock.marks:
                    clock.mark(mark_after)
                return out

            setattr(owner, name, kind(wrapper) if kind else wrapper)

        self._start = None
        original_render = engine_class.render

        def render(engine, depsgraph):
            clock.marks, clock._start = {}, time.perf_counter()
            return original_render(engine, depsgraph)

        engine_class.render = render
        wrap(render_module, "translate", mark_after="translated")
        wrap(render_module.run_settings, "session", mark_after="session built")
        wrap(readings.Reading, "from_accumulator", mark_before="first task merged", mark_after="image built",
             kind=lambda f: classmethod(lambda cls, *a, **k: f(*a, **k)))
        # The passes filled: update_result follows at once (RNA methods cannot be wrapped from Python).
        wrap(engine_class, "_fill", mark_after="first pixels", kind=staticmethod)

    def mark(self, name):
        self.marks[name] = time.perf_counter() - self._start


def _viewport(bpy, depsgraph, camera, moved=False):
    """Seconds from a depsgraph update (translation) to the viewport's first image, and after a view move."""
    from etendue.addon import settings as run_settings
    from etendue.addon.translate import translate
    from etendue.addon.viewport import ProgressiveRender, view_camera

    settings = bpy.context.scene.etendue
    published = threading.Event()
    render = ProgressiveRender(on_update=published.set)

    def first_image(translation, view_matrix):
        published.clear()
        start = time.perf_counter()
        window = camera.calc_matrix_camera(depsgraph, x=VIEW_SIZE[0], y=VIEW_SIZE[1])
        view = view_camera(view_matrix, window, VIEW_SIZE, translation.metres_per_unit)
        render.restart(run_settings.session(translation.scene, view, settings), settings.samples)
        published.wait()
        return time.perf_counter() - start

    start = time.perf_counter()
    translation = translate(depsgraph)
    translated = time.perf_counter() - start
    view_matrix = camera.matrix_world.inverted()
    first = translated + first_image(translation, view_matrix)
    rotation = view_matrix.copy()
    rotation[0][3] += 0.1  # the view slides 0.1 m
    move = first_image(translation, rotation)
    render.stop()
    return {"viewport_first_image_s": first, "viewport_translate_s": translated, "viewport_after_move_s": move}


def _case(name):
    """One case in this process (the environment set by the caller): a dict of times."""
    load = os.getloadavg()
    t = time.perf_counter()
    import bpy

    import etendue
    from etendue.addon import render as render_module
    from etendue.engine import jit
    from etendue.engine.run import readings
    imported = time.perf_counter() - t
    bpy.ops.wm.read_factory_settings(use_empty=True)
    triangles = _scene(bpy)
    clock = _F12Clock(bpy, render_module, readings)
    etendue.register()
    render_module.start_warm_up()  # as register does with Blender's interface up (bpy as a module is background)
    _render_settings(bpy.context.scene)
    out = {"case": name, "triangles": triangles, "import_s": imported, "loadavg_start": load}
    if CASES[name][1]:
        t = time.perf_counter()
        render_module._warming.join()
        out["warm_up_s"] = time.perf_counter() - t
    f12 = []
    for _ in range(2):  # a fresh process's first F12, then a second one
        bpy.ops.render.render()
        f12.append(dict(clock.marks))
    if not CASES[name][1]:
        t = time.perf_counter()
        render_module._warming.join()
        out["warm_up_left_s"] = time.perf_counter() - t
    out["f12"] = f12
    depsgraph = bpy.context.evaluated_depsgraph_get()
    out["viewport"] = [_viewport(bpy, depsgraph, bpy.context.scene.camera) for _ in range(2)]
    out["cold_compile_s"], out["compiled_kernels"] = jit.COLD_START.seconds, list(jit.COLD_START.kernels)
    out["loadavg_end"] = os.getloadavg()
    etendue.unregister()
    return out


def run(repeats=1, log=print):
    """Every case in a fresh process, ``repeats`` times (the warm ones; cold once); returns the results."""
    results = []
    for name, (label, _) in CASES.items():
        for _ in range(1 if name == "cold" else repeats):
            env = dict(os.environ)
            with tempfile.TemporaryDirectory(prefix="etendue-numba-") as cache:
                if name == "cold":
                    env["NUMBA_CACHE_DIR"] = cache
                out = subprocess.run([sys.executable, "-m", "bench.responsive", "--case", name], env=env,
                                     capture_output=True, text=True, check=True)
            result = json.loads(out.stdout.strip().splitlines()[-1])
            results.append(result)
            log(_lines(result, label))
    return results


def _lines(r, label):
    first, again = r["f12"]
    view, view2 = r["viewport"]
    steps = ", ".join(f"{k} {v:.2f}" for k, v in first.items())
    text = [f"{label} ({r['triangles']:,} triangles; load {r['loadavg_start'][0]:.2f} -> {r['loadavg_end'][0]:.2f}):",
            f"  F12 first pixels {first['first pixels']:.2f} s ({steps}); again in the same process "
            f"{again['first pixels']:.2f} s",
            f"  viewport first image {view['viewport_first_image_s']:.2f} s (translation "
            f"{view['viewport_translate_s']:.2f} s), after a view move {view['viewport_after_move_s']:.2f} s; "
            f"again {view2['viewport_first_image_s']:.2f} s, {view2['viewport_after_move_s']:.2f} s"]
    if "warm_up_s" in r:
        text.append(f"  warm-up (kernels loaded at register) {r['warm_up_s']:.2f} s")
    if r["compiled_kernels"]:
        text.append(f"  cold compile {r['cold_compile_s']:.2f} s ({', '.join(r['compiled_kernels'])}); "
                    f"warm-up still running after the first F12: {r.get('warm_up_left_s', 0):.2f} s")
    return "\n".join(text)


def main():
    parser = argparse.ArgumentParser(prog="python -m bench.responsive", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2, help="fresh processes per warm case")
    parser.add_argument("--case", choices=sorted(CASES), help=argparse.SUPPRESS)  # one case, in this process
    args = parser.parse_args()
    if args.case:
        print(json.dumps(_case(args.case)))
        return
    from .command import OUT

    results = run(args.repeats)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "responsive.json").write_text(json.dumps(results, indent=2))
    print(f"wrote {OUT / 'responsive.json'}")


if __name__ == "__main__":
    main()
