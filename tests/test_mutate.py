"""tools/mutate.py: every form of a module's name selects the same engine file, and its table names
files that exist (it must follow the engine's layout when modules move)."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
import mutate  # noqa: E402


@pytest.mark.parametrize("name", ["surfaces/dielectric", "surfaces.dielectric", "engine/surfaces/dielectric.py",
                                  "etendue.engine.surfaces.dielectric", "surfaces/dielectric.py"])
def test_a_module_is_named_by_its_path_or_its_dotted_name(name):
    assert mutate.module_path(name) == "surfaces/dielectric"


def test_an_unknown_module_is_refused_naming_the_ones_that_can_be_mutated():
    """The flat modules of old ("bsdfs") are gone: the error says which names exist."""
    with pytest.raises(ValueError, match=r"unknown module 'bsdfs': mutate one of .*surfaces/dielectric"):
        mutate.module_path("bsdfs")


def test_every_module_and_test_in_the_table_exists():
    """Each TESTS entry is an engine file, and its tests (paths as seen from mutants/, where the
    checkout is ``etendue``) are files of tests/engine."""
    assert len(mutate.TESTS) >= 21
    for module, tests in mutate.TESTS.items():
        assert (ROOT / "engine" / f"{module}.py").is_file(), module
        assert tests and all(t.startswith("etendue/tests/engine/test_") for t in tests), module
        assert all((ROOT / t.removeprefix("etendue/")).is_file() for t in tests), (module, tests)
