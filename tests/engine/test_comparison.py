"""Runs compared: z = (x_B - x_A) / sqrt(s_A^2 + s_B^2) against hand-made readings, its calibration on
independent real runs, and every entry that cannot be compared saying why."""

import json
import math

import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.report import comparison


def _record(name, power, error, **changes):
    record = {"name": name, "kind": "fibre", "units": "W", "band_nm": [400.0, 500.0], "status": "complete",
              "seed": 0, "samples": 1000, "power_W": power, "power_error_W": error, "frame": 1}
    record.update(changes)
    return record


def test_z_of_hand_made_readings():
    """A: 1.0 +/- 0.1 W, B: 1.5 +/- 0.2 W gives d = 0.5, sigma = sqrt(0.01 + 0.04) = 0.2236, z = 2.236
    (not flagged); B = 2.0 +/- 0.2 gives z = 1.0 / 0.2236 = 4.472 (flagged); B = 0.3 +/- 0.2 gives
    z = -3.131 (flagged: |z| counts)."""
    before = [_record("F", 1.0, 0.1)]
    for after, z, flagged in ((1.5, 0.5 / math.sqrt(0.05), False), (2.0, 1.0 / math.sqrt(0.05), True),
                              (0.3, -0.7 / math.sqrt(0.05), True)):
        [d] = comparison.compare(before, [_record("F", after, 0.2, seed=1)])
        assert d.sigma == pytest.approx(math.sqrt(0.05), rel=1e-15)
        assert d.z == pytest.approx(z, rel=1e-14) and d.flagged is flagged
        assert d.difference == pytest.approx(after - 1.0, rel=1e-15)
        line = d.line()
        assert line.startswith("F [frame 1]: P 1.000000e+00 -> ") and f"z = {z:+.2f}" in line
        assert ("<-- |z| > 3" in line) is flagged and "same seed" not in line


def test_observers_are_matched_by_name_and_frame():
    """Entries pair up by (name, frame), whatever their order; frame 2 of F is compared with frame 2."""
    before = [_record("F", 1.0, 0.1, frame=2), _record("F", 5.0, 0.1, frame=1), _record("G", 3.0, 0.3)]
    after = [_record("G", 3.3, 0.4), _record("F", 1.2, 0.1, frame=2), _record("F", 5.0, 0.1, frame=1)]
    found = {(d.name, d.frame): d for d in comparison.compare(before, after)}
    assert found["F", 2].z == pytest.approx(0.2 / math.sqrt(0.02), rel=1e-13)
    assert found["F", 1].z == 0.0
    assert found["G", 1].z == pytest.approx(0.3 / 0.5, rel=1e-13)


def test_entries_that_cannot_be_compared_say_why():
    """Missing from one run, failed, not run, unknown error (difference shown, no z), unknown value,
    other units, other band: "no comparison: <why>"; same seed and partial are noted; the summary counts."""
    before = [_record("only_A", 1.0, 0.1), _record("failed", 1.0, 0.1), _record("unknown", 1.0, 0.1),
              _record("photons", 1.0, 0.1), _record("band", 1.0, 0.1), _record("same", 1.0, 0.1),
              _record("nan", 1.0, 0.1), _record("notrun", 1.0, 0.1)]
    after = [_record("only_B", 1.0, 0.1),
             {"name": "failed", "status": "failed", "error": "failed: radius must be > 0", "frame": 1},
             _record("unknown", 1.25, None, seed=1), _record("photons", 1.0, 0.1, units="photons/s", seed=1),
             _record("band", 1.0, 0.1, band_nm=[380.0, 780.0], seed=1),
             _record("same", 1.5, 0.1, status="partial"), _record("nan", float("nan"), 0.1, seed=1),
             {"name": "notrun", "status": "not run", "frame": 1}]
    found = {d.name: d for d in comparison.compare(before, after)}
    assert found["only_B"].line() == "only_B [frame 1]: no comparison: not in A"
    assert found["only_A"].line() == "only_A [frame 1]: no comparison: not in B"
    assert found["failed"].line().endswith("no comparison: failed in B (failed: radius must be > 0)")
    assert found["notrun"].line().endswith("no comparison: not run in B")
    unknown = found["unknown"]
    assert unknown.z is None and unknown.difference == 0.25 and "d = +2.500e-01 W" in unknown.line()
    assert unknown.line().endswith("no comparison: the error is unknown in B")
    assert "P in W, B P in photons/s" in found["photons"].line()
    assert "no comparison: bands differ" in found["band"].line()
    assert "the value is unknown in B" in found["nan"].line()
    same = found["same"]
    assert same.z == pytest.approx(0.5 / math.sqrt(0.02), rel=1e-13) and same.flagged
    assert same.line().endswith("; B partial; same seed: the runs are not independent")
    summary = comparison.report(list(found.values()))[-1]
    assert summary == "1 compared, 1 with |z| > 3, 8 without comparison"


def test_identical_and_exact_readings():
    """sigma = 0: equal totals give z = 0, different ones an infinite z, flagged (no NaN)."""
    [equal] = comparison.compare([_record("F", 2.0, 0.0)], [_record("F", 2.0, 0.0, seed=1)])
    [moved] = comparison.compare([_record("F", 2.0, 0.0)], [_record("F", 1.0, 0.0, seed=1)])
    assert equal.z == 0.0 and not equal.flagged
    assert moved.z == -math.inf and moved.flagged


def test_z_of_independent_runs_is_standard_normal():
    """60 pairs of independent runs (seeds 0..119) of one fibre over an emitting disk, cone sampling
    (2000 samples: each total is a mean of many samples, close to normal): the z values have mean 0
    and standard deviation 1 within their sampling error (3 / sqrt(60) for the mean, sd of an sd of 60
    normals about 1 / sqrt(120) = 0.09: accepted 0.73-1.27) and at most 2 exceed |z| > 3 (expected 0.16)."""
    scene = et.Scene()
    scene.add(et.Disk(0.5), et.emitter(1.0), et.translate(0.0, 0.0, -1.0))
    fibre = et.Fibre(1e-3, np.radians(40.0))
    records = [et.observe(scene, fibre, samples=2000, band=et.Band(400.0, 500.0, 1), seed=s).record("F")
               for s in range(120)]
    z = np.array([comparison.difference(a, b).z for a, b in zip(records[::2], records[1::2])])
    assert abs(z.mean()) < 3 / math.sqrt(60)
    assert 0.73 < z.std(ddof=1) < 1.27
    assert np.count_nonzero(np.abs(z) > 3) <= 2


def test_settings_that_changed():
    assert comparison.changed_settings({"samples": 1000, "seed": 0, "bins": 4}, {"samples": 2000, "seed": 0}) == [
        "samples: 1000 -> 2000", "bins: 4 -> None"]


def test_load_and_previous(tmp_path):
    """load reads a readings.json's observers or names the file it cannot read; Previous reports nothing
    without a file, the comparison with one, and why not for an unreadable one."""
    path = tmp_path / "readings.json"
    assert comparison.Previous(path).report([_record("F", 1.0, 0.1)]) == []
    path.write_text(json.dumps({"scene": "s", "observers": [_record("F", 1.0, 0.1)], "images": []}))
    lines = comparison.Previous(path).report([_record("F", 1.5, 0.2, seed=2)])
    assert lines[0] == f"compared with the previous {path}:"
    assert lines[1].endswith(f"z = {0.5 / math.sqrt(0.05):+.2f}")
    assert lines[-1] == "1 compared, 0 with |z| > 3, 0 without comparison"
    path.write_text("{not json")
    [line] = comparison.Previous(path).report([])
    assert line.startswith(f"no comparison with the previous run: cannot read {path}")
    with pytest.raises(ValueError, match="no such file"):
        comparison.load(tmp_path / "missing.json")
    path.write_text(json.dumps([1, 2]))
    with pytest.raises(ValueError, match="no list of observers"):
        comparison.load(path)
