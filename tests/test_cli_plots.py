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
def demo(tmp_path_factory):
    """``demo`` run once without its camera (fibre, pixel, 32 x 32 CCD at 2 samples per pixel; seed 0): its folder."""
    out = tmp_path_factory.mktemp("demo")
    result = subprocess.run([sys.executable, "-m", "etendue", "demo", "--out", str(out), "--samples", "4000",
                             "--pixel-samples", "2", "--seed", "0", "--no-camera"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "compared with" not in result.stdout  # no earlier readings.json in the folder
    return out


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


def test_render_writes_plots_and_compares_with_the_previous_run(demo, tmp_path):
    """The demo wrote Fibre_spectrum.png, Pixel_spectrum.png (700 x 420) and CCD_power.png (1100 x 460),
    each named in its entry's "plot"; rendering demo.blend (seed 1) into a folder holding the demo's
    readings.json prints each observer's z, which equals (P_2 - P_1) / sqrt(s_1^2 + s_2^2) from the two
    readings.json files; ``compare A.json B.json`` prints the same lines; an unreadable file is one line."""
    before = json.loads((demo / "readings.json").read_text())["observers"]
    assert {o["name"]: o["plot"] for o in before} == {"Fibre": "Fibre_spectrum.png", "Pixel": "Pixel_spectrum.png",
                                                     "CCD": "CCD_power.png"}
    assert _png_size(demo / "Fibre_spectrum.png") == _png_size(demo / "Pixel_spectrum.png") == (700, 420)
    assert _png_size(demo / "CCD_power.png") == (1100, 460)
    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(demo / "readings.json", out / "readings.json")
    second = _render(demo / "demo.blend", out, "--seed", "1", "--samples", "4000", "--pixel-samples", "2")
    after = {o["name"]: o for o in json.loads((out / "readings.json").read_text())["observers"]}
    lines = second.stdout.splitlines()
    start = lines.index(f"compared with the previous {out / 'readings.json'}:")
    report = lines[start + 1:start + 5]
    for record in before:
        new = after[record["name"]]
        z = (new["power_W"] - record["power_W"]) / math.hypot(record["power_error_W"], new["power_error_W"])
        [line] = [line for line in report if line.startswith(f"{record['name']} [frame 1]: P ")]
        assert re.search(r"z = ([-+]\d+\.\d\d)", line).group(1) == f"{z:+.2f}"
    assert report[-1] == f"3 compared, {sum('<--' in line for line in report)} with |z| > 3, 0 without comparison"
    compared = subprocess.run([sys.executable, "-m", "etendue", "compare", str(demo / "readings.json"),
                               str(out / "readings.json")], capture_output=True, text=True, timeout=60)
    assert compared.returncode == 0, compared.stderr
    # The same lines but for the runs' labels (in the notes on status and trust): file names here.
    labels = {str(demo / "readings.json"): "previous run", str(out / "readings.json"): "this run"}
    relabelled = compared.stdout
    for path, label in labels.items():
        relabelled = relabelled.replace(path, label)
    assert relabelled.splitlines() == report
    missing = subprocess.run([sys.executable, "-m", "etendue", "compare", str(demo / "readings.json"),
                              str(tmp_path / "none.json")], capture_output=True, text=True, timeout=60)
    assert missing.returncode == 1 and missing.stderr == f"etendue: error: cannot read {tmp_path / 'none.json'}: no such file\n"


def test_render_without_matplotlib_warns_and_still_writes_the_readings(demo, tmp_path):
    """With matplotlib unimportable: exit status 0, readings.json with the fibre and the CCD (no "plot"),
    no PNG, and one warning on stderr saying how to get the plots (beside the demo's one scene warning: its
    smooth-shaded glass ball is traced flat)."""
    out = tmp_path / "out"
    result = _render(demo / "demo.blend", out, "--observer", "Fibre", "--observer", "CCD", "--samples", "2000",
                     "--pixel-samples", "2", program=("-c", WITHOUT_MATPLOTLIB))
    observers = json.loads((out / "readings.json").read_text())["observers"]
    assert {o["name"] for o in observers} == {"Fibre", "CCD"} and all("plot" not in o for o in observers)
    assert not list(out.glob("*.png"))
    warnings = [line for line in result.stderr.splitlines() if line.startswith("etendue: warning")]
    assert warnings == ["etendue: warning: object 'Glass ball': smooth shading traced flat (no interpolated normals; "
                        "a smooth 32 x 16 UV sphere: parity regions -2 % to +1 %)",
                        "etendue: warning: no plots: matplotlib cannot be imported (No module named 'matplotlib'); "
                        "install it with pip install matplotlib (the Blender extension bundles it)"]
