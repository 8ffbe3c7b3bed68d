"""The installable extension: built and validated by Blender's own tool, installed into a clean user
profile, enabled, and rendering and plotting there (a fresh Blender process that sees only what a
Blender install ships, as a user's would)."""

import concurrent.futures
import io
import json
import os
import subprocess
import sys
import tomllib
import zipfile
from importlib.metadata import distribution
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name, parse_wheel_filename

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import build_extension  # noqa: E402

INSTALL_AND_RENDER = r'''
import json, sys
import bpy
zip_path, exr_path, plot_dir, kernel_dir = sys.argv[1:5]
result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
import bl_ext.user_default.etendue as extension
from bl_ext.user_default.etendue.addon import exr, render
for obj in list(bpy.data.objects):  # an empty scene, keeping the preferences that enabled the extension
    bpy.data.objects.remove(obj)
bpy.ops.object.camera_add(location=(0, 0, 0))
bpy.context.scene.camera = bpy.context.object
bpy.ops.mesh.primitive_uv_sphere_add(radius=50.0)
material = bpy.data.materials.new("Glow")
if material.node_tree is None:
    material.use_nodes = True
nodes = material.node_tree.nodes
nodes.clear()
emission = nodes.new("ShaderNodeEmission")
emission.inputs["Strength"].default_value = 2.0
output = nodes.new("ShaderNodeOutputMaterial")
material.node_tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
bpy.context.object.data.materials.append(material)
scene = bpy.context.scene
scene.render.engine = "ETENDUE"
scene.render.resolution_x = scene.render.resolution_y = 8
scene.etendue.samples = 2
reading, band, warnings = render.render_camera(bpy.context.evaluated_depsgraph_get())
exr.write_exr(exr_path, {"radiance": reading.radiance_W_m2_sr})
from pathlib import Path
from bl_ext.user_default.etendue.engine.report import convergence  # its PNG needs the bundled matplotlib
import numpy
rng = numpy.random.default_rng(1)
runs = [convergence.Run("cone", quasi, n, k, 1.0 + rng.standard_normal() / n**0.5, 1.0 / n**0.5, n * 1e-4)
        for quasi in (False, True) for n in (64, 128, 256, 512) for k in range(8)]
plot = convergence.write(runs, convergence.table(runs), Path(plot_dir))[2]
from bl_ext.user_default.etendue.engine.report import plots  # the reading plots: matplotlib's Figure API, no pyplot
spectrum = Path(plot_dir) / "spectrum.png"
spectrum.write_bytes(plots.png(plots.spectrum_figure(
    {"name": "F", "band_nm": [400.0, 500.0], "bins": 2, "spectral_power_W_nm": [1.0, 2.0],
     "spectral_power_error_W_nm": [0.1, None], "power_W": 150.0, "power_error_W": 5.0, "status": "complete"})))
sys.path.insert(0, kernel_dir)
import tiny_kernel  # a kernel made with the extension's jit.kernel, after register set the cache directory
from bl_ext.user_default.etendue.engine import jit
twice = tiny_kernel.twice(1.5)
import embreex, matplotlib, contourpy, kiwisolver, PIL, fontTools, dateutil, numba, llvmlite, numpy
files = {m.__name__: m.__file__ for m in (embreex, matplotlib, contourpy, kiwisolver, PIL, fontTools, dateutil,
                                          numba, llvmlite, numpy)}
print(json.dumps({"install": sorted(result), "module": extension.__name__,
                  "engines": [getattr(e, "bl_idname", "") for e in bpy.types.RenderEngine.__subclasses__()],
                  "plot": str(plot), "spectrum": str(spectrum), "files": files, "numpy": numpy.__version__,
                  "twice": twice, "kernel_cache": tiny_kernel.twice.stats.cache_path,
                  "jit_status": jit.COLD_START.status()}))
extension.unregister()
'''


def blender_site_packages(directory):
    """``directory`` filled with links to bpy and what the bpy wheel pulls in (numpy, requests, ...) and
    nothing else: the Python packages a Blender install ships, without this venv's matplotlib, embreex."""
    directory.mkdir()
    todo, seen = ["bpy"], set()
    while todo:
        dist = distribution(todo.pop())
        if (name := canonicalize_name(dist.metadata["Name"])) in seen:
            continue
        seen.add(name)
        todo += [r.name for r in map(Requirement, dist.requires or [])
                 if not r.marker or r.marker.evaluate({"extra": ""})]
        for top in {Path(f).parts[0] for f in dist.files if ".." not in Path(f).parts} - {"__pycache__"}:
            if not (directory / top).exists():
                (directory / top).symlink_to(dist.locate_file(top))
    return directory


def install_and_render(package, directory):
    """This platform's zip of ``package`` installed into a clean profile under ``directory`` and rendering
    there (INSTALL_AND_RENDER, in a fresh process): (its return code, stdout, stderr, the paths it wrote).
    Popen, not subprocess.run: a test below replaces subprocess.run while this may run in the background."""
    profile, exr, kernels = directory / "profile", directory / "inside.exr", directory / "kernels"
    kernels.mkdir()
    (kernels / "tiny_kernel.py").write_text(
        "from bl_ext.user_default.etendue.engine.jit import kernel\n\n\n"
        "@kernel\ndef twice(x):\n    return 2.0 * x\n")
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(profile), MPLCONFIGDIR=str(directory / "mpl"),
               PYTHONPATH=str(blender_site_packages(directory / "blender-site-packages")))
    env.pop("NUMBA_CACHE_DIR", None)
    this_platform = build_extension.blender_ext_module().platform_from_this_system()
    with subprocess.Popen([sys.executable, "-S", "-c", INSTALL_AND_RENDER, str(package[this_platform]), str(exr),
                           str(directory / "report"), str(kernels)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, env=env, cwd=directory) as process:
        stdout, stderr = process.communicate(timeout=600)
    return process.returncode, stdout, stderr, {"profile": profile, "exr": exr, "python": env["PYTHONPATH"]}


_BACKGROUND = {}  # "package", "install": futures of the jobs start_in_background started


def start_in_background(items, directory):
    """Called by tests/conftest.py once the session's tests are collected: when tests here that need the
    zips are among them, build them (minutes: Blender's tool compresses every wheel) and, if the install
    test is too, install and render (a cold compile of every kernel in the clean profile) in a thread,
    while the other tests run: both are other processes, mostly on one core."""
    mine = [item for item in items if item.module.__name__ == __name__]
    if not any("package" in item.fixturenames for item in mine):
        return
    install = any(item.originalname == "test_installs_in_a_clean_profile_renders_and_plots" for item in mine)
    pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="package")
    _BACKGROUND["package"] = pool.submit(build_extension.build, directory / "dist")
    if install:
        (directory / "install").mkdir()
        _BACKGROUND["install"] = pool.submit(lambda: install_and_render(_BACKGROUND["package"].result(),
                                                                        directory / "install"))
    pool.shutdown(wait=False)


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    """{Blender platform: its zip}, as ``./dev build`` writes them (built in the background when the
    session started: :func:`start_in_background`)."""
    if "package" in _BACKGROUND:
        return _BACKGROUND["package"].result()
    return build_extension.build(tmp_path_factory.mktemp("dist"))


def blender_platform(tag):
    """``linux-x64``, ``windows-x64``, ``macos-arm64``... for a wheel's platform tag (``None``: any)."""
    if tag.platform == "any":
        return None
    system = next(s for prefix, s in (("manylinux", "linux"), ("win", "windows"), ("macosx", "macos"))
                  if tag.platform.startswith(prefix))
    return f"{system}-{'arm64' if tag.platform.endswith('arm64') else 'x64'}"


def installs_on(wheels_tags):
    """[(python, platform)] the wheels of these tag sets install on, sorted."""
    return sorted(target for tags in wheels_tags for target in {(t.interpreter, blender_platform(t)) for t in tags})


def test_each_platform_zip_holds_the_extension_and_only_its_wheels(package):
    """One zip per manifest platform, with the manifest at its root and the engine, and, of the wheels the
    manifest lists, exactly those for its platform, as its generated manifest says: each binary one
    (embreex, numba, llvmlite, matplotlib, ...) once per Python, each pure-Python one once, no numpy.
    Together the zips hold every listed wheel, so none is listed for a platform the manifest lacks."""
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert sorted(package) == sorted(manifest["platforms"]) == sorted(build_extension.PLATFORMS)
    assert not {"macos-x64", "linux-arm64"} & set(manifest["platforms"])  # numba 0.68, embreex: no wheels
    listed = sorted(w.removeprefix("./") for w in manifest["wheels"])
    in_zips = set()
    for platform, path in package.items():
        archive = zipfile.ZipFile(path)
        names = archive.namelist()
        assert "blender_manifest.toml" in names and "engine/integrator/path.py" in names and "engine/jit.py" in names
        assert not any(n.startswith(("tests/", "bench/", ".venv")) or "numpy" in n for n in names)
        wheels = sorted(n for n in names if n.startswith("wheels/"))
        generated = tomllib.loads(archive.read("blender_manifest.toml").decode())["build"]["generated"]
        assert generated["platforms"] == [platform]
        assert sorted(w.removeprefix("./") for w in generated["wheels"]) == wheels
        parsed = [(name, str(version), tags) for name, version, _, tags in
                  (parse_wheel_filename(Path(w).name) for w in wheels)]
        assert wheels == [w for w in listed if blender_platform(next(iter(parse_wheel_filename(Path(w).name)[3])))
                          in (platform, None)]
        for name, version, binary in build_extension.WHEELS:
            mine = [tags for n, v, tags in parsed if (n, v) == (canonicalize_name(name), version)]
            if binary:
                assert installs_on(mine) == [(f"cp{python}", platform) for python in build_extension.PYTHONS], name
            else:
                assert len(mine) == 1 and {t.platform for t in mine[0]} == {"any"}, name
                assert "py3" in {t.interpreter for t in mine[0]}, name
        assert {n for n, _, _ in parsed} == {canonicalize_name(n) for n, _, _ in build_extension.WHEELS}
        in_zips |= set(wheels)
    assert sorted(in_zips) == listed


def test_an_out_of_date_wheel_list_names_the_files(package, monkeypatch):
    """(After the background build, ``package``, which the monkeypatching would disturb.) When PyPI's wheels and the manifest's list differ, the build stops and says which to add/remove;
    when the manifest's platforms differ from those the build fetches wheels for, it says which they must be."""
    listed = sorted(Path(w).name for w in tomllib.loads((ROOT / "blender_manifest.toml").read_text())["wheels"])
    monkeypatch.setattr(build_extension, "fetch_wheels", lambda directory: listed[1:] + ["new-1.0-py3-none-any.whl"])
    with pytest.raises(RuntimeError) as error:
        build_extension.build()
    assert "add ['new-1.0-py3-none-any.whl']" in str(error.value) and f"remove ['{listed[0]}']" in str(error.value)
    monkeypatch.setitem(build_extension.PLATFORMS, "macos-x64", ("macosx_13_0_x86_64",))
    with pytest.raises(RuntimeError, match=r"platforms must be exactly \['linux-x64', 'macos-arm64', 'macos-x64'"):
        build_extension.build()


def test_wheels_already_fetched_are_kept_and_only_the_missing_one_is_asked_for(package, tmp_path, monkeypatch):
    """(After the background build, ``package``, which the monkeypatching would disturb.) With every listed wheel in the directory but one, and a stale one, fetch_wheels asks pip once, for
    that one wheel's name, version, platform and Python, removes the stale wheel and returns the list."""
    listed = sorted(Path(w).name for w in tomllib.loads((ROOT / "blender_manifest.toml").read_text())["wheels"])
    missing = "numba-0.68.1-cp311-cp311-win_amd64.whl"
    for name in set(listed) - {missing}:
        (tmp_path / name).touch()
    (tmp_path / "numba-0.67.0-cp311-cp311-win_amd64.whl").touch()
    calls = []

    def pip(arguments, check):
        calls.append(arguments)
        (Path(arguments[arguments.index("--dest") + 1]) / missing).touch()

    monkeypatch.setattr(build_extension.subprocess, "run", pip)
    assert build_extension.fetch_wheels(tmp_path) == listed
    assert sorted(p.name for p in tmp_path.iterdir()) == listed
    [call] = calls
    assert call[call.index("download") + 1:call.index("--no-deps")] == ["numba==0.68.1"]
    assert call[call.index("--platform") + 1] == "win_amd64" and call[call.index("--python-version") + 1] == "311"


# numpy as Blender ships it: 1.26.4 with Blender 4.5 (CPython 3.11); 2.2, the oldest that bpy 5.3 accepts,
# with Blender 5.x (CPython 3.13).
BLENDER_NUMPY = {"3.11": "1.26.4", "3.13": "2.2.0"}
SYSTEMS = {"linux": ("linux", "Linux"), "windows": ("win32", "Windows"), "macos": ("darwin", "Darwin")}


def test_bundled_wheels_need_only_each_other_and_blenders_numpy(package):
    """In each platform's zip and for each Python, every requirement of every bundled wheel that applies
    there is met by a wheel in the same zip at a version it accepts, or is numpy at the version Blender
    ships."""
    for platform, path in package.items():
        system = SYSTEMS[platform.partition("-")[0]]
        outer = zipfile.ZipFile(path)
        wheels = []  # (name, version, requirements, [python] it installs on)
        for entry in (n for n in outer.namelist() if n.startswith("wheels/")):
            name, version, _, tags = parse_wheel_filename(Path(entry).name)
            with zipfile.ZipFile(io.BytesIO(outer.read(entry))) as inner:
                metadata = inner.read(next(n for n in inner.namelist() if n.count("/") == 1 and
                                           n.endswith(".dist-info/METADATA"))).decode()
            requires = [Requirement(line.split(":", 1)[1]) for line in metadata.splitlines()
                        if line.startswith("Requires-Dist:")]
            tag = next(iter(tags))
            pythons = [f"3.{tag.interpreter[3:]}"] if tag.interpreter.startswith("cp") else list(BLENDER_NUMPY)
            wheels.append((name, version, requires, pythons))
        for python in BLENDER_NUMPY:
            here = {name: version for name, version, _, pythons in wheels if python in pythons}
            assert {"matplotlib", "embreex", "numba", "llvmlite"} <= set(here) and "numpy" not in here, platform
            environment = {"python_version": python, "python_full_version": f"{python}.0", "extra": "",
                           "sys_platform": system[0], "platform_system": system[1]}
            for name, _, requires, pythons in wheels:
                for requirement in requires if python in pythons else ():
                    if requirement.marker and not requirement.marker.evaluate(environment):
                        continue
                    have = BLENDER_NUMPY[python] if requirement.name == "numpy" else here.get(
                        canonicalize_name(requirement.name))
                    assert have and requirement.specifier.contains(have, prereleases=True), \
                        f"{name} needs {requirement} on {platform} Python {python}, bundled: {have}"


def test_installs_in_a_clean_profile_renders_and_plots(package, tmp_path, read_exr):  # run: start_in_background
    """This platform's zip, installed with Blender's operator into an empty BLENDER_USER_RESOURCES, by a
    Python that sees only bpy and what Blender ships with it (numpy...; ``-S`` keeps this venv's
    site-packages out): the module is ``bl_ext.user_default.etendue``, the ETENDUE engine is registered,
    embreex, numba, llvmlite, matplotlib and its dependencies are unpacked for this platform and imported
    from the profile (numpy is Blender's), the convergence report and a spectrum plot write their PNGs,
    and a camera inside a sphere of Emission strength 2 renders radiance 2 everywhere. A kernel compiled
    there (no NUMBA_CACHE_DIR) caches its machine code in Blender's user directory for the extension,
    ``<user>/extensions/.user/user_default/etendue``, and its cold start says so once on stderr."""
    if "install" in _BACKGROUND:
        returncode, stdout, stderr, paths = _BACKGROUND["install"].result()
    else:
        returncode, stdout, stderr, paths = install_and_render(package, tmp_path)
    assert returncode == 0, stderr[-2000:]
    profile, exr = paths["profile"], paths["exr"]
    report = json.loads([line for line in stdout.splitlines() if line.startswith("{")][-1])
    assert report["install"] == ["FINISHED"] and report["module"] == "bl_ext.user_default.etendue"
    assert "ETENDUE" in report["engines"]
    site_packages = profile / f"extensions/.local/lib/python{sys.version_info[0]}.{sys.version_info[1]}/site-packages"
    numpy_file = report["files"].pop("numpy")
    assert not Path(numpy_file).is_relative_to(profile) and numpy_file.startswith(paths["python"])  # Blender's
    assert {"numba", "llvmlite"} <= set(report["files"])
    assert all(Path(f).is_relative_to(site_packages) for f in report["files"].values()), report["files"]
    assert report["twice"] == 3.0
    user_directory = profile / "extensions/.user/user_default/etendue"
    assert Path(report["kernel_cache"]).is_relative_to(user_directory), report["kernel_cache"]
    assert list(Path(report["kernel_cache"]).glob("tiny_kernel.twice-*.nbi"))
    assert stderr.count("compiling kernels (first run on this machine) ...") == 1, stderr[-2000:]
    assert report["jit_status"].startswith("kernels compiled in ")
    assert Path(report["plot"]).read_bytes().startswith(b"\x89PNG")
    assert Path(report["spectrum"]).read_bytes().startswith(b"\x89PNG")
    sys.path.insert(0, str(ROOT))  # read_exr imports etendue.addon.exr
    radiance = read_exr(exr)["radiance"]
    assert radiance.shape == (8, 8) and abs(float(radiance.mean()) - 2.0) < 1e-6
