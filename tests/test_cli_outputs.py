"""The command line under faults: SIGINT/SIGTERM mid-run, a write that fails, an empty scene, a .blend
carrying scripts. Each runs ``python -m etendue`` in a subprocess and checks what it left on disk."""

import json
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from test_cli import LAMP

BUILD = LAMP + r'''
if sys.argv[3] == "floor":  # lit grey floor, out of the fibres' view, in the camera's: a noisy image
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(1.0, 0.0, -0.2))
for name, samples in (("Slow", int(sys.argv[2])), ("Later", 1000)):
    fibre = bpy.data.objects.new(name, None)
    bpy.context.collection.objects.link(fibre)
    fibre.location = (0.0, 0.0, 2.0)
    fibre.etendue.observer.kind = "FIBRE"
    fibre.etendue.observer.radius = 1e-3
    fibre.etendue.observer.acceptance_angle = np.radians(5.0)
    fibre.etendue.observer.sampling = "TARGETED"
    fibre.etendue.observer.samples = samples
    fibre.etendue.observer.bins = 1
camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
bpy.context.collection.objects.link(camera)
camera.location = (0.5 if sys.argv[3] == "floor" else 0.0, 0.0, 0.5)
bpy.context.scene.camera = camera
bpy.context.scene.render.resolution_x = bpy.context.scene.render.resolution_y = 64
bpy.context.scene.etendue.samples = 1
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
etendue.unregister()
'''


def _build(path, slow_samples, floor):
    built = subprocess.run([sys.executable, "-c", BUILD, str(path), str(slow_samples), floor], capture_output=True,
                           text=True, timeout=120)
    assert built.returncode == 0, built.stderr[-2000:]
    return path


@pytest.fixture(scope="module")
def slow_blend(tmp_path_factory):
    """Fibre "Slow" of 10^9 samples (minutes) 2 m above an emitting sphere, then fibre "Later" and a
    64x64 camera."""
    return _build(tmp_path_factory.mktemp("slow") / "slow.blend", 10**9, "-")


@pytest.fixture(scope="module")
def quick_blend(tmp_path_factory):
    """The same with 20,000 samples for "Slow", and the camera looking at a lit floor (a noisy image)."""
    return _build(tmp_path_factory.mktemp("quick") / "quick.blend", 20_000, "floor")


def _render(blend, out, *options, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "etendue", "render", str(blend), "--out", str(out),
                             "--batch", "20000", *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kwargs)


def _interrupt_when_observing(process, number):
    """Send signal ``number`` once the slow observer has reported progress (its first task merged)."""
    lines = []
    for line in process.stderr:
        lines.append(line)
        if line.strip().startswith("Slow:"):
            break
    process.send_signal(number)
    start = time.monotonic()
    stdout, stderr = process.communicate(timeout=120)
    return stdout, "".join(lines) + stderr, time.monotonic() - start


def _check_what_finished(out, process, stdout, stderr, number):
    """The outputs of a run of slow_blend stopped by signal ``number`` while "Slow" observed: exit status
    128 + signal, no traceback; Slow's partial reading (fewer samples than asked, still a measurement:
    inside 5 sigma of the closed form of test_cli.py's frame test at h = 2 m), "Later" recorded as "not
    run", the camera not rendered, readings.json saying which signal. Returns readings.json."""
    assert process.returncode == 128 + number == {signal.SIGINT: 130, signal.SIGTERM: 143}[number], stderr[-3000:]
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    document = json.loads((out / "readings.json").read_text())
    slow, later = document["observers"]
    assert document["interrupted"] == signal.Signals(number).name
    assert slow["name"] == "Slow" and (slow["status"], slow["stopped_by"]) == ("partial", "cancel")
    assert 0 < slow["samples"] < 10**9
    h = 2.0
    expected = np.pi * 0.1**2 * 400.0 * 2 * np.pi * (1 - h / np.sqrt(h * h + 1e-6))
    assert abs(slow["power_W"] - expected) < 5 * slow["power_error_W"]
    assert later == {"name": "Later", "status": "not run", "frame": 1}
    assert "not rendered" in stdout and f"interrupted by {signal.Signals(number).name}" in stderr
    return document


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_mid_observation_writes_what_finished(slow_blend, tmp_path, number):
    """SIGINT or SIGTERM while the first fibre observes: what finished is kept (:func:`_check_what_finished`),
    readings.json naming only files that exist. The folder is
    reused: an earlier run's plots of "Later" and image of the camera (not run this time) are removed, a
    file of the user's stays."""
    out = tmp_path / "out"
    out.mkdir()
    for stale in ("Later_spectrum.png", "Later_power.exr", "slow.exr", "notes.txt"):
        (out / stale).write_bytes(b"an earlier run's")
    process = _render(slow_blend, out)
    stdout, stderr, seconds = _interrupt_when_observing(process, number)
    document = _check_what_finished(out, process, stdout, stderr, number)
    slow = document["observers"][0]
    assert document["images"] == [] and document["files"] == [slow["plot"]] == ["Slow_spectrum.png"]
    assert (out / slow["plot"]).stat().st_size > 0
    assert sorted(p.name for p in out.iterdir()) == [".etendue.lock", "Slow_spectrum.png", "notes.txt",
                                                     "readings.json"]
    assert seconds < 30  # one task in flight per thread, not the hours asked for


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_to_the_process_group_on_two_local_workers_writes_what_finished(slow_blend, tmp_path, number):
    """--workers 2 (a local Dask cluster) and the signal sent to the whole process group, as a terminal's
    Ctrl-C does (SIGINT) or `kill -TERM -PGID` (SIGTERM): the workers do not die mid-task, the command
    keeps what finished exactly as in-process (:func:`_check_what_finished`) within seconds and leaves no
    worker process behind (every descendant seen during the run is gone)."""
    import psutil

    out = tmp_path / "out"
    process = _render(slow_blend, out, "--workers", "2", start_new_session=True)  # its own process group
    for line in process.stderr:
        if line.strip().startswith("Slow:"):
            break
    descendants = psutil.Process(process.pid).children(recursive=True)
    assert len(descendants) >= 2  # the two workers (and multiprocessing's resource tracker)
    os.killpg(process.pid, number)
    start = time.monotonic()
    stdout, stderr = process.communicate(timeout=120)
    seconds = time.monotonic() - start
    _check_what_finished(out, process, stdout, stderr, number)
    _, alive = psutil.wait_procs(descendants, timeout=15)
    assert alive == []
    with pytest.raises(ProcessLookupError):  # nothing of the group is left
        os.killpg(process.pid, 0)
    assert seconds < 30


def test_a_signal_mid_camera_render_writes_the_partial_image(slow_blend, tmp_path, read_exr):
    """SIGINT while the camera renders (after fibre "Later", chosen by name): the camera EXR is written,
    whole, with what finished, its entry in readings.json says "partial", exit status 130. (How a partial
    image counts its samples per pixel is the readings' business, not checked here.)"""
    out = tmp_path / "out"
    process = _render(slow_blend, out, "--observer", "Later", "--pixel-samples", "1000000")
    for line in process.stderr:
        if line.strip().startswith("Camera:"):
            break
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    document = json.loads((out / "readings.json").read_text())
    assert [o["status"] for o in document["observers"]] == ["complete"]
    assert document["images"] == [{"name": "Camera", "file": "slow.exr", "frame": 1, "status": "partial"}]
    channels = read_exr(out / "slow.exr")  # the file is whole: every channel reads, finite
    assert sorted(channels) == sorted(["R", "G", "B", "A", "radiance", "rel_error", "samples"])
    assert all(c.shape == (64, 64) and np.all(np.isfinite(c)) for c in channels.values())


def _fsize_limit(limit):
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails with EFBIG instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_write_the_disk_refuses_is_named_and_leaves_no_truncated_file(quick_blend, tmp_path):
    """A file size limit of 4 KiB (RLIMIT_FSIZE: the kernel refuses the write with EFBIG, as a full disk
    does with ENOSPC): the 64x64 camera EXR (7 channels of noise, > 4 KiB) fails with the operating system's reason
    named, no file and no temporary file is left under any name, the readings still get written (they
    fit) and name no image; exit status 1."""
    out = tmp_path / "out"
    out.mkdir()
    process = _render(quick_blend, out, preexec_fn=_fsize_limit(4096))
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 1, stderr[-2000:]
    errors = [line for line in stderr.splitlines() if line.startswith("etendue: error")]
    assert len(errors) == 1 and "quick.exr" in errors[0] and "File too large" in errors[0]
    document = json.loads((out / "readings.json").read_text())
    assert [o["status"] for o in document["observers"]] == ["complete", "complete"]
    assert document["images"] == [] and document["files"] == []
    assert sorted(p.name for p in out.iterdir()) == [".etendue.lock", "readings.json"]


def test_a_scene_without_observers_or_camera_says_so(tmp_path):
    """An empty scene (no observer, no camera): exit status 1 with one line saying so, no readings.json."""
    blend = tmp_path / "empty.blend"
    script = ("import sys, bpy, etendue; etendue.register(); bpy.ops.wm.read_factory_settings(use_empty=True); "
              "bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1]); etendue.unregister()")
    assert subprocess.run([sys.executable, "-c", script, str(blend)], capture_output=True, timeout=120).returncode == 0
    result = subprocess.run([sys.executable, "-m", "etendue", "render", str(blend), "--out", str(tmp_path / "o")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    errors = [line for line in result.stderr.splitlines() if line.startswith("etendue: error")]
    assert len(errors) == 1 and "no Étendue observer and no camera" in errors[0]
    assert not (tmp_path / "o" / "readings.json").exists()


def test_a_second_render_into_a_busy_folder_is_refused(slow_blend, quick_blend, tmp_path):
    """While one render writes to --out, a second one into the same folder is refused at once, naming
    the first one's process; the first goes on undisturbed."""
    out = tmp_path / "out"
    first = _render(slow_blend, out)
    try:
        for line in first.stderr:
            if line.strip().startswith("Slow:"):
                break
        second = subprocess.run([sys.executable, "-m", "etendue", "render", str(quick_blend), "--out", str(out)],
                                capture_output=True, text=True, timeout=120)
        assert second.returncode == 1
        assert f"another Étendue run (process {first.pid})" in second.stderr
        assert first.poll() is None
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=120)
    assert json.loads((out / "readings.json").read_text())["observers"][0]["name"] == "Slow"


SCRIPTED = r'''
import sys, bpy, etendue
etendue.register()
bpy.ops.wm.read_factory_settings(use_empty=True)
marker_text, marker_driver, path = sys.argv[1:4]
text = bpy.data.texts.new("payload.py")  # run at load when scripts are allowed
text.write(f"open({marker_text!r}, 'w').write('text block ran')\n")
text.use_module = True
lamp = bpy.data.objects.new("Lamp", None)
bpy.context.collection.objects.link(lamp)
driver = lamp.driver_add("location", 0).driver  # a Python expression: evaluated only with scripts allowed
driver.type = "SCRIPTED"
driver.expression = f"open({marker_driver!r}, 'w').write('driver ran') * 0"
fibre = bpy.data.objects.new("Fibre", None)
bpy.context.collection.objects.link(fibre)
fibre.etendue.observer.kind = "FIBRE"
bpy.ops.wm.save_as_mainfile(filepath=path)
bpy.ops.wm.read_factory_settings(use_empty=True)  # bpy 4.5 hangs at exit while a Python driver is loaded
etendue.unregister()
'''

OPEN_WITH_AUTORUN = r'''
import sys, bpy
bpy.context.preferences.filepaths.use_scripts_auto_execute = True  # the host trusts every file
if sys.argv[1] == "cli":
    from etendue import cli
    sys.exit(cli.main(["render", sys.argv[2], "--out", sys.argv[3], "--samples", "100"]))
bpy.ops.wm.open_mainfile(filepath=sys.argv[2])
bpy.context.scene.frame_set(1)
bpy.ops.wm.read_factory_settings(use_empty=True)  # as above
'''


def test_the_cli_opens_blend_files_with_scripts_disabled(tmp_path):
    """A .blend holding a text block registered as a module and a driver expression, each writing a
    file when run. Opened by plain bpy with auto-run on, both run (the payload works); rendered by the
    command line under the same auto-run setting, neither runs (and the render itself goes on: the
    fibre, which sees nothing, fails with "no emitter", exit status 1)."""
    blend = tmp_path / "scripted.blend"
    markers = [tmp_path / "text_ran", tmp_path / "driver_ran"]
    built = subprocess.run([sys.executable, "-c", SCRIPTED, *map(str, markers), str(blend)], capture_output=True,
                           text=True, timeout=120)
    assert built.returncode == 0, built.stderr[-2000:]
    for marker in markers:
        marker.unlink(missing_ok=True)  # saving evaluated the driver once
    rendered = subprocess.run([sys.executable, "-c", OPEN_WITH_AUTORUN, "cli", str(blend), str(tmp_path / "out")],
                              capture_output=True, text=True, timeout=120)
    assert rendered.returncode == 1 and "no emitter" in rendered.stderr, rendered.stderr[-2000:]
    assert not any(marker.exists() for marker in markers)
    opened = subprocess.run([sys.executable, "-c", OPEN_WITH_AUTORUN, "open", str(blend)], capture_output=True,
                            text=True, timeout=120)
    assert opened.returncode == 0, opened.stderr[-2000:]
    assert [marker.read_text() for marker in markers] == ["text block ran", "driver ran"]


BROKEN = LAMP + r'''
bpy.ops.mesh.primitive_cube_add(size=0.1, location=(0.0, 0.0, -3.0))
bpy.context.object.name = "Flattened"
bpy.context.object.scale = (1.0, 0.0, 1.0)
for name in ("Left", "Right"):
    fibre = bpy.data.objects.new(name, None)
    bpy.context.collection.objects.link(fibre)
    fibre.location = (0.0, 0.0, 2.0)
    fibre.etendue.observer.kind = "FIBRE"
    fibre.etendue.observer.samples = 1000
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
etendue.unregister()
'''


def test_warnings_are_printed_once_and_the_render_goes_on(tmp_path):
    """An object scaled by 0 on one axis beside a lamp and two fibres: the warning naming it and why is
    printed on stderr once (both fibres carry it in readings.json), and both fibres are measured."""
    blend = tmp_path / "broken.blend"
    built = subprocess.run([sys.executable, "-c", BROKEN, str(blend)], capture_output=True, text=True, timeout=120)
    assert built.returncode == 0, built.stderr[-2000:]
    result = subprocess.run([sys.executable, "-m", "etendue", "render", str(blend), "--out", str(tmp_path / "o")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    warning = "etendue: warning: object 'Flattened': transform matrix is singular"
    assert result.stderr.count(warning) == 1
    observers = json.loads((tmp_path / "o" / "readings.json").read_text())["observers"]
    assert [o["status"] for o in observers] == ["complete", "complete"]
    assert all(any("'Flattened'" in w for w in o["warnings"]) for o in observers)
