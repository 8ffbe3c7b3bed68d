"""The command line and the README: the main job runs and writes what it promises."""

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_demo_writes_readings(tmp_path):
    """``python -m etendue demo`` saves demo.blend, measures its observers, renders its camera.

    One line per observer and camera on stdout; readings.json with every documented key; the
    camera EXR (R, G, B, A, radiance, rel_error, samples) and the CCD power map on disk.
    """
    result = subprocess.run(
        [sys.executable, "-m", "etendue", "demo", "--out", str(tmp_path), "--samples", "20000",
         "--pixel-samples", "2"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "demo.blend").stat().st_size > 0
    document = json.loads((tmp_path / "readings.json").read_text())
    assert {o["kind"] for o in document["observers"]} == {"fibre", "pixel", "ccd"}
    keys = {"name", "kind", "sampling", "band_nm", "bins", "status", "seed", "effects", "truncated_paths",
            "power_W", "power_error_W", "radiance_W_m2_sr", "radiance_error_W_m2_sr", "etendue_m2_sr",
            "samples", "seconds", "wavelengths_nm", "spectral_power_W_nm", "spectral_power_error_W_nm"}
    for observer in document["observers"]:
        assert keys <= set(observer) and observer["status"] == "complete"
        assert observer["power_W"] > 0 and observer["power_error_W"] > 0
        if observer["kind"] != "ccd":
            assert len(observer["spectral_power_W_nm"]) == observer["bins"]
    files = {image["file"] for image in document["images"]}
    assert {"demo.exr", "CCD_power.exr"} <= files
    for name in files:
        assert (tmp_path / name).stat().st_size > 0
    assert result.stdout.count("samples") == 4


def test_render_of_unreadable_blend_fails_with_one_line(tmp_path):
    """A file that is not a .blend: exit status 1 and one line on stderr naming it."""
    bad = tmp_path / "bad.blend"
    bad.write_text("not a blend file")
    result = subprocess.run([sys.executable, "-m", "etendue", "render", str(bad), "--out", str(tmp_path / "o")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.startswith("etendue: error")]
    assert len(lines) == 1 and "bad.blend" in lines[0]


def test_demo_bad_arguments_fail_with_one_line(tmp_path):
    """Invalid input ends with exit status 1 and one line on stderr, no traceback: ``python -m etendue``
    (the process) for --samples 0; the other checks of the same kind call :func:`etendue.cli.main` in this
    process (its return value is the exit status ``__main__`` passes to ``sys.exit``)."""
    result = subprocess.run(
        [sys.executable, "-m", "etendue", "demo", "--out", str(tmp_path), "--samples", "0"],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1 and "samples" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("option, value", [
    ("--batch", "0"),
    ("--target-error", "2"), ("--target-error", "-0.1"), ("--target-error", "nan"), ("--target-error", "0"),
    ("--time-limit", "-1"), ("--time-limit", "nan"), ("--time-limit", "inf"), ("--time-limit", "0"),
])
def test_options_out_of_range_fail_with_one_line(tmp_path, capsys, option, value):
    """A count < 1 (--batch) and out-of-range or non-finite --target-error (a relative error in (0, 1])
    and --time-limit (seconds > 0) end with status 1 and one line naming the option and the value, before
    anything runs (no demo.blend). In this process (the command's process is checked above and in
    test_render_of_unreadable_blend_fails_with_one_line): the status is main's return value."""
    from etendue import cli

    status = cli.main(["demo", "--out", str(tmp_path), option, value])
    err = capsys.readouterr().err
    assert status == 1 and "Traceback" not in err and err.count("\n") == 1
    lines = [line for line in err.splitlines() if line.startswith("etendue: error")]
    assert len(lines) == 1 and option in lines[0] and value in lines[0]
    assert not (tmp_path / "demo.blend").exists()


def test_readme_example_runs():
    """The README's Python example runs as written and prints a positive power."""
    readme = (ROOT / "README.md").read_text()
    example = re.search(r"```python\n(.*?)```", readme, re.S).group(1)
    result = subprocess.run([sys.executable, "-c", example], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert float(result.stdout.split()[0]) > 0


def test_readme_commands_are_the_ci_commands():
    """The README's first commands are the ones CI and users run: ./dev demo and ./dev test."""
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```sh\n(.*?)```", readme, re.S).group(1)
    assert block.splitlines()[0].startswith("./dev demo --out")
    assert block.splitlines()[1].startswith("./dev test")
    assert "./dev test" in (ROOT / ".ci" / "run").read_text()


def test_engine_never_imports_blender():
    """The architecture rule: engine/ imports neither bpy nor mathutils (checked on the source)."""
    for path in (ROOT / "engine").rglob("*.py"):
        text = path.read_text()
        assert not re.search(r"^\s*(import|from)\s+(bpy|mathutils)\b", text, re.M), path


LAMP = r'''
import sys, bpy, numpy as np, etendue
etendue.register()
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.1)
sphere = bpy.context.object
sphere.etendue.shape = "SPHERE"
material = bpy.data.materials.new("Lamp")
material.etendue.emission_spectrum = "FLAT"
material.etendue.radiance = 1.0
sphere.data.materials.append(material)
'''
"""Script start: an empty scene holding an exact sphere of radius 0.1 m at the origin, flat L = 1 /nm."""

BUILD_ANIMATED = LAMP + r'''
fibre = bpy.data.objects.new("Fibre", None)
bpy.context.collection.objects.link(fibre)
fibre.etendue.observer.kind = "FIBRE"
fibre.etendue.observer.radius = 1e-3
fibre.etendue.observer.acceptance_angle = np.radians(5.0)
fibre.etendue.observer.sampling = "TARGETED"
fibre.etendue.observer.samples = 40000
fibre.etendue.observer.bins = 1
for frame, height in ((1, 2.0), (2, 4.0)):
    fibre.location = (0.0, 0.0, height)
    fibre.keyframe_insert("location", frame=frame)
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
etendue.unregister()
'''


def test_render_frame_range_renders_frame_by_frame(tmp_path):
    """--frames 1-2 measures each frame: a fibre keyframed from h = 2 m to 4 m above a flat emitting
    sphere reads P(h) = pi R^2 L dlambda 2 pi (1 - h / sqrt(h^2 + r^2)) at each (|z| < 4 per frame)."""
    blend = tmp_path / "animated.blend"
    built = subprocess.run([sys.executable, "-c", BUILD_ANIMATED, str(blend)], capture_output=True, text=True,
                           timeout=120)
    assert built.returncode == 0, built.stderr[-2000:]
    result = subprocess.run([sys.executable, "-m", "etendue", "render", str(blend), "--out", str(tmp_path / "o"),
                             "--frames", "1-2", "--no-camera"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    records = json.loads((tmp_path / "o" / "readings.json").read_text())["observers"]
    assert [r["frame"] for r in records] == [1, 2]
    for record, h in zip(records, (2.0, 4.0)):
        expected = 3.141592653589793 * 0.1**2 * 400.0 * 2 * 3.141592653589793 * (1 - h / (h * h + 1e-6) ** 0.5)
        assert abs(record["power_W"] - expected) < 4 * record["power_error_W"]


@pytest.fixture(scope="module")
def animated_blend(tmp_path_factory):
    """The BUILD_ANIMATED scene saved once for the module's cluster tests."""
    blend = tmp_path_factory.mktemp("animated") / "animated.blend"
    built = subprocess.run([sys.executable, "-c", BUILD_ANIMATED, str(blend)], capture_output=True, text=True,
                           timeout=120)
    assert built.returncode == 0, built.stderr[-2000:]
    return blend


def test_render_on_two_local_workers_reads_what_in_process_reads(animated_blend, tmp_path):
    """--workers 2 observes on a local Dask cluster of two worker processes (127.0.0.1): the readings
    are the in-process ones bit for bit (fixed samples and seed: 5 tasks), only the wall times differ."""
    readings, stderr = {}, {}
    for label, where in (("here", []), ("cluster", ["--workers", "2"])):
        result = subprocess.run([sys.executable, "-m", "etendue", "render", str(animated_blend), "--out",
                                 str(tmp_path / label), "--frames", "2", "--seed", "5", "--samples", "300000",
                                 "--no-camera", *where], capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr[-2000:]
        observers = json.loads((tmp_path / label / "readings.json").read_text())["observers"]
        readings[label] = [{k: v for k, v in o.items() if k != "seconds"} for o in observers]
        stderr[label] = result.stderr
    assert readings["cluster"] == readings["here"] and readings["here"][0]["status"] == "complete"
    assert "(2 workers)" in stderr["cluster"] and "Dask" not in stderr["here"]


def test_render_with_unreachable_scheduler_fails_fast_with_one_line(animated_blend, tmp_path):
    """--scheduler with nothing listening there: exit status 1 within seconds, one line naming it."""
    with socket.socket() as probe:  # a free loopback port: nothing listens there once it is closed
        probe.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
    result = subprocess.run([sys.executable, "-m", "etendue", "render", str(animated_blend), "--out",
                             str(tmp_path / "o"), "--scheduler", address], capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.startswith("etendue: error")]
    assert len(lines) == 1 and address in lines[0] and "Traceback" not in result.stderr


def test_samples_is_the_cap_of_a_target_error(tmp_path):
    """--samples with --target-error: the demo pixel cannot reach 1 % in 20,000 samples (~10 %): the
    reading records the target, that it was not reached, the cap as the reason and a forecast; the line
    on stdout says so."""
    result = subprocess.run(
        [sys.executable, "-m", "etendue", "demo", "--out", str(tmp_path), "--observer", "Pixel", "--no-camera",
         "--samples", "20000", "--target-error", "0.01"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    (pixel,) = json.loads((tmp_path / "readings.json").read_text())["observers"]
    assert (pixel["status"], pixel["stopped_by"], pixel["target_reached"]) == ("partial", "samples", False)
    assert pixel["samples"] == pixel["samples_requested"] == 20_000
    assert pixel["target_rel_error"] == pytest.approx(0.01, rel=1e-7)  # Blender keeps it in float32
    assert pixel["rel_error"] > 0.01 and pixel["samples_to_target"] > 0 and pixel["seconds_to_target"] > 0
    line = next(line for line in result.stdout.splitlines() if line.startswith("Pixel"))
    assert "target 1 % not reached: stopped at the cap of 20,000 samples before reaching the target (error " in line
    assert "; about " in line


def test_camera_honours_the_time_limit(tmp_path):
    """--time-limit also stops the camera: 100,000 samples per pixel cannot run in 1 s, so the camera's line
    says partial, stopped by the time limit."""
    result = subprocess.run(
        [sys.executable, "-m", "etendue", "demo", "--out", str(tmp_path), "--observer", "Fibre", "--samples", "2000",
         "--pixel-samples", "100000", "--time-limit", "1"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    line = next(line for line in result.stdout.splitlines() if line.startswith("Camera"))
    assert "partial (time limit 1 s)" in line and "of 100,000 samples per pixel" in line
    seconds = float(line.split(" s, ")[0].rsplit(", ", 1)[1])
    assert 1.0 <= seconds < 10.0


def test_convergence_prints_table_reasons_and_verdict(animated_blend, tmp_path):
    """``convergence`` with a settable range and replicates: one table line per strategy (status,
    slope interval), the verdict, and the four files; a replicate count below 8 fails with one line
    before anything runs."""
    result = subprocess.run([sys.executable, "-m", "etendue", "convergence", str(animated_blend), "--observer",
                             "Fibre", "--out", str(tmp_path), "--max-samples", "2048", "--min-samples", "128",
                             "--points", "5"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    lines = result.stdout.splitlines()
    table = [line for line in lines if re.match(r"(cone|targeted)( \+ RQMC)? +(asymptotic|pre-asymptotic) ", line)]
    assert len(table) == 4 and all(re.search(r"[+-]\d\.\d\d \[[+-]\d\.\d\d, [+-]\d\.\d\d\]", t) for t in table)
    assert any(line.startswith(("recommended:", "no clear winner:", "no recommendation:")) for line in lines)
    for name in ("convergence.csv", "summary.csv", "convergence.png", "replicates.csv"):
        assert (tmp_path / name).stat().st_size > 0
    bad = subprocess.run([sys.executable, "-m", "etendue", "convergence", str(animated_blend), "--observer", "Fibre",
                          "--out", str(tmp_path / "bad"), "--replicates", "4"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 1 and "replicates" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "bad" / "summary.csv").exists()
