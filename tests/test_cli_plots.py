"""The command line's plots and comparisons: DIR/<observer>_spectrum.png and DIR/<ccd>_power.png, the
comparison with the readings.json already in DIR, ``python -m etendue compare``, and a run without
matplotlib (a clear warning, readings.json still written)."""

import json
import math
import re
import shutil
import struct
import subprocess
import sys

import pytest

BUILD = r'''
import sys, bpy, numpy as np, etendue
etendue.register()
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.1)
sphere = bpy.context.object
sphere.etendue.shape = "SPHERE"
material = bpy.data.materials.new("Lamp")
material.etendue.emission_spectrum = "BLACKBODY"
material.etendue.temperature = 3000.0
sphere.data.materials.append(material)
for name, kind in (("Fibre", "FIBRE"), ("CCD", "CCD")):
    obj = bpy.data.objects.new(name, None)
    bpy.context.collection.objects.link(obj)
    obj.location = (0.0, 0.0, 2.0)
    settings = obj.etendue.observer
    settings.kind, settings.bins, settings.samples = kind, 4, 20000 if kind == "FIBRE" else 64
    settings.radius, settings.acceptance_angle, settings.sampling = 1e-3, np.radians(5.0), "TARGETED"
    settings.width = settings.height = 0.01
    settings.pixels_x = settings.pixels_y = 4
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
etendue.unregister()
'''

WITHOUT_MATPLOTLIB = r'''
import importlib.abc, sys

class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(f"No module named {name!r}")

sys.meta_path.insert(0, Block())
from etendue.cli import main
sys.exit(main(sys.argv[1:]))
'''


@pytest.fixture(scope="module")
def blend(tmp_path_factory):
    """A fibre and a 4 x 4 CCD 2 m above a 3000 K blackbody sphere (4 bins over 380-780 nm)."""
    path = tmp_path_factory.mktemp("plots") / "plots.blend"
    built = subprocess.run([sys.executable, "-c", BUILD, str(path)], capture_output=True, text=True, timeout=120)
    assert built.returncode == 0, built.stderr[-2000:]
    return path


def _render(blend, out, *options, program=("-m", "etendue")):
    result = subprocess.run([sys.executable, *program, "render", str(blend), "--out", str(out), "--no-camera",
                             *options], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    return result


def _png_size(path):
    """(width, height) from a PNG's IHDR chunk (after the 8-byte signature, length and type)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_render_writes_plots_and_compares_with_the_previous_run(blend, tmp_path):
    """The first run writes Fibre_spectrum.png (700 x 420) and CCD_power.png (1100 x 460), named in
    each entry's "plot", and prints no comparison; a second run into the same folder (seed 1) prints
    each observer's z, which equals (P_2 - P_1) / sqrt(s_1^2 + s_2^2) from the two readings.json files;
    ``compare A.json B.json`` prints the same lines."""
    out = tmp_path / "out"
    first = _render(blend, out, "--seed", "0")
    assert "compared with" not in first.stdout
    before = json.loads((out / "readings.json").read_text())["observers"]
    assert {o["name"]: o["plot"] for o in before} == {"Fibre": "Fibre_spectrum.png", "CCD": "CCD_power.png"}
    assert _png_size(out / "Fibre_spectrum.png") == (700, 420) and _png_size(out / "CCD_power.png") == (1100, 460)
    shutil.copy(out / "readings.json", tmp_path / "A.json")
    second = _render(blend, out, "--seed", "1")
    after = {o["name"]: o for o in json.loads((out / "readings.json").read_text())["observers"]}
    lines = second.stdout.splitlines()
    start = lines.index(f"compared with the previous {out / 'readings.json'}:")
    report = lines[start + 1:start + 4]
    for record in before:
        new = after[record["name"]]
        z = (new["power_W"] - record["power_W"]) / math.hypot(record["power_error_W"], new["power_error_W"])
        [line] = [line for line in report if line.startswith(f"{record['name']} [frame 1]: P ")]
        assert re.search(r"z = ([-+]\d+\.\d\d)", line).group(1) == f"{z:+.2f}"
    assert report[-1] == "2 compared, " + f"{sum('<--' in line for line in report)} with |z| > 3, 0 without comparison"
    compared = subprocess.run([sys.executable, "-m", "etendue", "compare", str(tmp_path / "A.json"),
                               str(out / "readings.json")], capture_output=True, text=True, timeout=60)
    assert compared.returncode == 0, compared.stderr
    assert compared.stdout.splitlines() == report
    missing = subprocess.run([sys.executable, "-m", "etendue", "compare", str(tmp_path / "A.json"),
                              str(tmp_path / "none.json")], capture_output=True, text=True, timeout=60)
    assert missing.returncode == 1 and missing.stderr == f"etendue: error: cannot read {tmp_path / 'none.json'}: no such file\n"


def test_render_without_matplotlib_warns_and_still_writes_the_readings(blend, tmp_path):
    """With matplotlib unimportable: exit status 0, readings.json with both observers (no "plot"), no
    PNG, and one warning on stderr saying how to get the plots."""
    out = tmp_path / "out"
    result = _render(blend, out, program=("-c", WITHOUT_MATPLOTLIB))
    observers = json.loads((out / "readings.json").read_text())["observers"]
    assert [o["name"] for o in observers] == ["Fibre", "CCD"] and all("plot" not in o for o in observers)
    assert not list(out.glob("*.png"))
    warnings = [line for line in result.stderr.splitlines() if line.startswith("etendue: warning")]
    assert warnings == ["etendue: warning: no plots: matplotlib cannot be imported (No module named 'matplotlib'); "
                        "install it with pip install matplotlib (the Blender extension bundles it)"]
