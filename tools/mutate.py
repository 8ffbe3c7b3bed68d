"""Mutation testing of one engine module with mutmut 3 (``./dev mutate MODULE [--sample N] [--seed S]``).

MODULE names a file of the engine's packages as a path or a dotted name: ``surfaces/dielectric``,
``surfaces.dielectric``, ``engine/surfaces/dielectric.py`` and ``etendue.engine.surfaces.dielectric``
are the same module (those in TESTS below can be mutated).

mutmut 3 names a mutant after its file's path relative to where it runs (engine/surfaces/dielectric.py
-> ``engine.surfaces.dielectric.x_f__mutmut_1``) and activates it only in functions whose
``__module__`` equals that prefix. The repository root is the package ``etendue`` (pyproject
package-dir {"etendue" = "."}), so the tests import ``etendue.engine.surfaces.dielectric`` and, run from
the root, no mutant would ever be active (every mutant "survives"). This script therefore runs
mutmut from a staging directory ``mutants/`` (git-ignored) holding a symlink ``etendue -> ..`` and its
own pyproject.toml: the mutated copy lands in ``mutants/work-MODULE/etendue/engine/`` (MODULE with "-"
for "/": ``work-surfaces-dielectric``), mutant names start with ``etendue.engine.``, and the tests,
copied to ``mutants/work-MODULE/etendue/tests/``, import the mutated package first on sys.path.

Each module is tested against a fast subset of the suite (TESTS below); mutmut runs, per mutant, only
the tests of that subset that call the mutated function. ``--sample N --seed S`` runs a random sample
of N of the module's mutants (random.Random(S).sample over the sorted names); results accumulate in
mutants/work-MODULE (delete it when the module's subset gains test files: mutmut keeps its map of
tests to functions there and does not recollect it), and the script ends with the count per status of
the mutants it ran and the names of those not killed (``python -m mutmut show NAME`` from mutants/
shows one). Use under nice: the machine is shared.
"""

import argparse
import json
import os
import random
import subprocess
import sys
from pathlib import Path

from mutmut.stats import status_by_exit_code

ROOT = Path(__file__).resolve().parent.parent
STAGE = ROOT / "mutants"
_TRANSPORT = "etendue/tests/engine/test_validation_transport.py"
_INPUTS = "etendue/tests/engine/test_validation_inputs.py"
_MODELS = "etendue/tests/engine/test_validation_models.py"
_MEDIA = "etendue/tests/engine/test_radiometry_media.py"
_FLUORESCENCE = "etendue/tests/engine/test_radiometry_fluorescence.py"
_VOXELS = "etendue/tests/engine/test_voxels.py"
_ENCLOSURE = "etendue/tests/engine/test_radiometry_enclosure.py"
_SURFACES = [_MODELS, "etendue/tests/engine/test_radiometry_surfaces.py", _TRANSPORT,
             "etendue/tests/engine/test_bsdfs.py", "etendue/tests/engine/test_textures.py"]
_LIGHTS = [_INPUTS, "etendue/tests/engine/test_radiometry_lights.py", _TRANSPORT]
_OBSERVERS = [_INPUTS, "etendue/tests/engine/test_radiometry_fibre.py", _ENCLOSURE,
              "etendue/tests/engine/test_radiometry_lights.py", _TRANSPORT]
_PHASE_AND_MEDIA = [_MODELS, _MEDIA, _VOXELS, _TRANSPORT]
_SCENE = [_INPUTS, "etendue/tests/engine/test_api_validation.py", "etendue/tests/engine/test_effects.py",
          _ENCLOSURE, _TRANSPORT]
# Each module (its path under engine/, without .py) and the fast subset of the suite that tests it.
TESTS = {
    **{f"surfaces/{name}": _SURFACES for name in ("base", "diffuse", "conductor", "dielectric", "transparent", "mix")},
    **{f"lights/{name}": _LIGHTS for name in ("point", "distant", "sampler")},
    "lights/planar": _LIGHTS + ["etendue/tests/engine/test_planar_lights.py"],
    **{f"observers/{name}": _OBSERVERS for name in ("base", "apertures", "cameras")},
    "media/medium": _PHASE_AND_MEDIA,
    "media/phase": _PHASE_AND_MEDIA,
    "media/fluorescence": [_FLUORESCENCE],
    "scene/scene": _SCENE,
    "scene/compiled": _SCENE,
    "sampling/warps": [_INPUTS, "etendue/tests/engine/test_sampling.py", _TRANSPORT],
    "integrator/path": [_ENCLOSURE, "etendue/tests/engine/test_radiometry_surfaces.py", _MEDIA, _FLUORESCENCE,
                        _TRANSPORT],
    "integrator/segments": [_MEDIA, _VOXELS, _FLUORESCENCE, _TRANSPORT],
}


def module_path(name):
    """The module ``name`` (a path or dotted name, with or without ``etendue``/``engine`` and ``.py``)
    as its path under engine/ without .py, e.g. "surfaces/dielectric"; ValueError naming the modules
    that can be mutated when it is none of them."""
    path = name.strip().removesuffix(".py").replace(".", "/").strip("/")
    for prefix in ("etendue/", "engine/"):
        path = path.removeprefix(prefix)
    if path not in TESTS:
        raise ValueError(f"unknown module {name!r}: mutate one of {', '.join(sorted(TESTS))} "
                         "(a path under engine/ or a dotted name; TESTS in tools/mutate.py)")
    return path


def _toml_list(items):
    return "[" + ", ".join(json.dumps(str(i)) for i in items) + "]"


def _work(module):
    """The work directory's name of ``module`` ("surfaces/dielectric" -> "work-surfaces-dielectric")."""
    return "work-" + module.replace("/", "-")


def stage(module):
    """Write mutants/ (symlink and config) for ``module`` (a path under engine/ without .py)."""
    STAGE.mkdir(exist_ok=True)
    link = STAGE / "etendue"
    if not link.is_symlink():
        link.symlink_to("..", target_is_directory=True)
    config = f"""# Written by tools/mutate.py for engine/{module}.py; regenerated on every run.
[tool.mutmut]
source_paths = ["etendue/engine"]
only_mutate = ["etendue/engine/{module}.py"]
also_copy = ["etendue/__init__.py", "etendue/tests/engine"]
mutants_dir = "{_work(module)}"
pytest_add_cli_args = ["-p", "no:cacheprovider"]
pytest_add_cli_args_test_selection = {_toml_list(TESTS[module])}
use_git_change_detection = false

[tool.pytest.ini_options]
addopts = "-q"
"""
    (STAGE / "pyproject.toml").write_text(config)


def _env():
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)  # the mutated copy must be the only etendue on the path
    return env


def _meta(module):
    return STAGE / _work(module) / "etendue" / "engine" / f"{module}.py.meta"


def mutant_names(module):
    """Every mutant name of ``module`` (generating the mutants first if needed), sorted."""
    meta = _meta(module)
    if not meta.exists():
        code = ("import os, sys; from mutmut import __main__ as m; m.config(); os.makedirs(m.get_mutants_dir(), "
                "exist_ok=True); m.copy_src_dir(); m.copy_also_copy_files(); m.create_mutants(1)")
        subprocess.run([sys.executable, "-c", code], cwd=STAGE, env=_env(), check=True)
    return sorted(json.loads(meta.read_text())["exit_code_by_key"])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("module", help="engine module: surfaces/dielectric or surfaces.dielectric (TESTS)")
    parser.add_argument("--sample", type=int, default=0, help="run a random sample of this many mutants (0: all)")
    parser.add_argument("--seed", type=int, default=11, help="seed of the sample")
    parser.add_argument("--max-children", type=int, default=1)
    args = parser.parse_args(argv)
    try:
        module = module_path(args.module)
    except ValueError as error:
        parser.error(str(error))
    stage(module)
    names = mutant_names(module)
    chosen = random.Random(args.seed).sample(names, min(args.sample, len(names))) if args.sample else names
    print(f"engine/{module}.py: {len(names)} mutants, running {len(chosen)} (seed {args.seed})", flush=True)
    command = [sys.executable, "-m", "mutmut", "run", "--max-children", str(args.max_children)]
    code = subprocess.run(command + (chosen if args.sample else []), cwd=STAGE, env=_env()).returncode
    summarise(module, chosen)
    return code


def summarise(module, names):
    """Print the count per status of ``names`` and the names not killed."""
    results = json.loads(_meta(module).read_text())["exit_code_by_key"]
    status = {name: status_by_exit_code[results.get(name)] for name in names}
    counts = {s: sum(1 for v in status.values() if v == s) for s in sorted(set(status.values()))}
    print(f"engine/{module}.py: {counts}")
    for name in sorted(n for n, s in status.items() if s != "killed"):
        print(f"  {status[name]}: {name}")


if __name__ == "__main__":
    sys.exit(main())
