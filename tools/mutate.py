"""Mutation testing of one engine module with mutmut 3 (``./dev mutate MODULE [--sample N] [--seed S]``).

mutmut 3 names a mutant after its file's path relative to where it runs (engine/bsdfs.py ->
``engine.surfaces.bsdfs.x_f__mutmut_1``) and activates it only in functions whose ``__module__`` equals
that prefix. The repository root is the package ``etendue`` (pyproject package-dir {"etendue" = "."}),
so the tests import ``etendue.engine.surfaces.bsdfs`` and, run from the root, no mutant would ever be active
(every mutant "survives"). This script therefore runs mutmut from a staging directory ``mutants/``
(git-ignored) holding a symlink ``etendue -> ..`` and its own pyproject.toml: the mutated copy lands
in ``mutants/work-MODULE/etendue/engine/``, mutant names start with ``etendue.engine.``, and the
tests, copied to ``mutants/work-MODULE/etendue/tests/``, import the mutated package first on sys.path.

Each module is tested against a fast subset of the suite (TESTS below); mutmut runs, per mutant, only
the tests of that subset that call the mutated function. ``--sample N --seed S`` runs a random sample
of N of the module's mutants (random.Random(S).sample over the sorted names); results accumulate in
mutants/work-MODULE (delete it when the module's subset gains test files: mutmut keeps its map of
tests to functions there and does not recollect it), and the script ends with the count per status of the mutants it ran and the
names of those not killed (``python -m mutmut show NAME`` from mutants/ shows one). Use under nice:
the machine is shared.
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
MODULES = ("bsdfs", "media", "lights", "observers", "sampling", "integrator", "segments", "fluorescence")
_TRANSPORT = "etendue/tests/engine/test_validation_transport.py"
_INPUTS = "etendue/tests/engine/test_validation_inputs.py"
_MODELS = "etendue/tests/engine/test_validation_models.py"
_MEDIA = "etendue/tests/engine/test_radiometry_media.py"
_FLUORESCENCE = "etendue/tests/engine/test_radiometry_fluorescence.py"
_VOXELS = "etendue/tests/engine/test_voxels.py"
TESTS = {
    "bsdfs": [_MODELS, "etendue/tests/engine/test_radiometry_surfaces.py", _TRANSPORT],
    "media": [_MODELS, _MEDIA, _VOXELS, _TRANSPORT],
    "lights": [_INPUTS, "etendue/tests/engine/test_radiometry_lights.py", _TRANSPORT],
    "observers": [_INPUTS, "etendue/tests/engine/test_radiometry_fibre.py",
                  "etendue/tests/engine/test_radiometry_enclosure.py", "etendue/tests/engine/test_radiometry_lights.py",
                  _TRANSPORT],
    "sampling": [_INPUTS, "etendue/tests/engine/test_sampling.py", _TRANSPORT],
    "integrator": ["etendue/tests/engine/test_radiometry_enclosure.py", "etendue/tests/engine/test_radiometry_surfaces.py",
                   _MEDIA, _FLUORESCENCE, _TRANSPORT],
    "segments": [_MEDIA, _VOXELS, _FLUORESCENCE, _TRANSPORT],
    "fluorescence": [_FLUORESCENCE],
}


def _toml_list(items):
    return "[" + ", ".join(json.dumps(str(i)) for i in items) + "]"


def stage(module):
    """Write mutants/ (symlink and config) for ``module``."""
    STAGE.mkdir(exist_ok=True)
    link = STAGE / "etendue"
    if not link.is_symlink():
        link.symlink_to("..", target_is_directory=True)
    config = f"""# Written by tools/mutate.py for engine/{module}.py; regenerated on every run.
[tool.mutmut]
source_paths = ["etendue/engine"]
only_mutate = ["etendue/engine/{module}.py"]
also_copy = ["etendue/__init__.py", "etendue/tests/engine"]
mutants_dir = "work-{module}"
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
    return STAGE / f"work-{module}" / "etendue" / "engine" / f"{module}.py.meta"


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
    parser.add_argument("module", choices=MODULES)
    parser.add_argument("--sample", type=int, default=0, help="run a random sample of this many mutants (0: all)")
    parser.add_argument("--seed", type=int, default=11, help="seed of the sample")
    parser.add_argument("--max-children", type=int, default=1)
    args = parser.parse_args(argv)
    stage(args.module)
    names = mutant_names(args.module)
    chosen = random.Random(args.seed).sample(names, min(args.sample, len(names))) if args.sample else names
    print(f"engine/{args.module}.py: {len(names)} mutants, running {len(chosen)} (seed {args.seed})", flush=True)
    command = [sys.executable, "-m", "mutmut", "run", "--max-children", str(args.max_children)]
    code = subprocess.run(command + (chosen if args.sample else []), cwd=STAGE, env=_env()).returncode
    summarise(args.module, chosen)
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
