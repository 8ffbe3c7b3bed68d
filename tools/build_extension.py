"""Build and validate Étendue's installable extension zips, one per platform (``./dev build``).

1. Fetch the wheels the manifest lists from PyPI into ``wheels/`` (git-ignored, never committed; any
   other wheel there is removed so the zips hold exactly these; a wheel already there is kept and not
   asked for again): embreex, numba and llvmlite (the compiled kernels), and matplotlib (the plots) with
   its run-time dependencies, each binary one for every platform in :data:`PLATFORMS` and for CPython
   3.11 = Blender 4.5 LTS and 3.13 = Blender 5.x, each pure-Python one once for all. numpy is never
   bundled: Blender ships it (1.26 in 4.5, 2.x in 5.x).
2. Validate the source tree and build ``dist/etendue-<version>-<platform>.zip`` for each platform with
   Blender's own extension tool (``blender_ext.py build --split-platforms``, shipped inside the bpy wheel;
   it needs only the standard library): each zip holds, and its generated manifest lists, only the
   wheels for its platform.

Exit status 1 with one line on stderr when a wheel cannot be fetched, the manifest's wheel or platform
list is out of date, or Blender's validator refuses the package.
"""

import importlib.util
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# (name, exact version, binary?): a binary wheel is fetched per platform and Python, a pure-Python one
# (py3-none-any) once. Blender's Python has none of these but numpy (1.26.4 in 4.5, 2.x in 5.x), so
# every pin must work with both; pip's resolver for matplotlib and numba gives the same set plus numpy.
WHEELS = (
    ("embreex", "4.4.0.post1", True),
    ("numba", "0.68.1", True),  # numpy >= 1.24
    ("llvmlite", "0.50.0", True),  # numba 0.68's
    ("matplotlib", "3.11.2", True),  # numpy >= 1.25
    ("contourpy", "1.3.3", True),  # numpy >= 1.25; 1.4 needs numpy 2 and Python 3.12
    ("kiwisolver", "1.5.1", True),
    ("pillow", "13.0.0", True),
    ("fonttools", "4.69.1", False),  # the pure-Python wheel: the compiled ones only add speed-ups
    ("cycler", "0.12.1", False),
    ("packaging", "26.4", False),
    ("pyparsing", "3.3.3", False),
    ("python-dateutil", "4.0.0", False),
    ("tzdata", "2026.6", False),  # python-dateutil 4's
)
# Blender platform -> the pip --platform tags to ask for (pip does not widen manylinux tags by itself);
# PyPI answers with the wheel each platform can install. These are the platforms where every binary
# wheel above exists for both Pythons, and the manifest's ``platforms`` must be exactly these: not
# macOS x64 (numba 0.68 has no wheel for it), not Linux arm64 (embreex has none), not Windows arm64
# (llvmlite 0.50 and numba 0.68 have cp313 wheels only).
PLATFORMS = {
    "linux-x64": ("manylinux_2_28_x86_64", "manylinux_2_17_x86_64"),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_14_0_arm64",),
}
PYTHONS = ("311", "313")


def _kept(directory, requirement, python, platform, tool):
    """The wheel in ``directory`` that pip would fetch for ``requirement`` (``name==version``) on
    CPython 3.``python`` and Blender ``platform`` (``None`` for a pure-Python one), or ``None``."""
    name, version = requirement.split("==")
    for wheel in sorted(directory.glob("*.whl")):
        parts = wheel.stem.split("-")  # name-version[-build]-python-abi-platform
        if (parts[0].lower(), parts[1]) != (name.replace("-", "_").lower(), version):
            continue
        if platform is None:
            if parts[-1] == "any":
                return wheel.name
        elif parts[-3] == f"cp{python}" and any(platform in tool.blender_platforms_from_wheel_platform(tag)
                                                 for tag in parts[-1].split(".")):
            return wheel.name
    return None


def fetch_wheels(directory):
    """Download every wheel the extension bundles into ``directory`` (those already there are kept) and
    remove any other wheel there; returns their file names."""
    tool = blender_ext_module()
    binary = [f"{name}=={version}" for name, version, is_binary in WHEELS if is_binary]
    pure = [f"{name}=={version}" for name, version, is_binary in WHEELS if not is_binary]
    jobs = [(binary, platform, python, "cp") for platform in PLATFORMS for python in PYTHONS]
    jobs.append((pure, None, PYTHONS[0], "py"))
    directory.mkdir(exist_ok=True)
    fetched = set()
    for requirements, platform, python, implementation in jobs:
        kept = {r: _kept(directory, r, python, platform, tool) for r in requirements}
        fetched.update(name for name in kept.values() if name)
        if not (wanted := [r for r, name in kept.items() if name is None]):
            continue
        tags = PLATFORMS[platform] if platform else ("any",)
        with tempfile.TemporaryDirectory() as tmp:  # tells which files this call gave
            subprocess.run([sys.executable, "-m", "pip", "download", *wanted, "--no-deps",
                            "--only-binary=:all:", *(arg for tag in tags for arg in ("--platform", tag)),
                            "--python-version", python, "--implementation", implementation, "--dest", tmp,
                            "--quiet"], check=True)
            for wheel in Path(tmp).glob("*.whl"):
                partial = directory / f"{wheel.name}.part"  # a copy cut short is never taken as a wheel
                shutil.move(wheel, partial)
                partial.replace(directory / wheel.name)
                fetched.add(wheel.name)
    for stale in directory.glob("*.whl"):
        if stale.name not in fetched:
            stale.unlink()
    return sorted(fetched)


def blender_ext():
    """Path of Blender's extension command-line tool inside the installed bpy package."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("Blender's Python module bpy is not installed (./dev installs it)")
    found = sorted(Path(spec.submodule_search_locations[0]).glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise RuntimeError("blender_ext.py not found inside the bpy package")
    return found[-1]


def blender_ext_module():
    """Blender's extension tool as a module (for its wheel-platform rules)."""
    spec = importlib.util.spec_from_file_location("blender_ext", blender_ext())
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def build(output_dir=ROOT / "dist"):
    """Fetch wheels, check the manifest, validate and build; returns ``{platform: zip path}``."""
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    if sorted(manifest.get("platforms", [])) != sorted(PLATFORMS):
        raise RuntimeError(f"blender_manifest.toml's platforms must be exactly {sorted(PLATFORMS)}, "
                           "where every bundled wheel exists (tools/build_extension.py, PLATFORMS)")
    fetched = fetch_wheels(ROOT / "wheels")
    listed = {Path(w).name for w in manifest.get("wheels", [])}
    missing, extra = sorted(set(fetched) - listed), sorted(listed - set(fetched))
    if missing or extra:
        raise RuntimeError(f"blender_manifest.toml's wheels list is out of date: add {missing}, remove {extra}")
    tool = blender_ext()
    subprocess.run([sys.executable, str(tool), "validate", str(ROOT)], check=True, stdout=subprocess.DEVNULL)
    output_dir.mkdir(exist_ok=True)
    subprocess.run([sys.executable, str(tool), "build", "--split-platforms", "--source-dir", str(ROOT),
                    "--output-dir", str(output_dir)], check=True, stdout=subprocess.DEVNULL)
    paths = {platform: output_dir / f"{manifest['id']}-{manifest['version']}-{platform.replace('-', '_')}.zip"
             for platform in PLATFORMS}
    if missing := [path.name for path in paths.values() if not path.is_file()]:
        raise RuntimeError(f"the build wrote no {', '.join(missing)}")
    return paths


def main():
    try:
        for path in build().values():
            print(path)
    except (RuntimeError, subprocess.CalledProcessError) as error:
        print(f"build_extension: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
