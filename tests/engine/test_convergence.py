"""The convergence report: measured errors from independent replicates, slopes with intervals, heavy
tails flagged, forecasts and the recommendation only from the asymptotic regime."""

import csv
import math

import numpy as np
import pytest
from scipy import special, stats

from etendue import engine as et
from etendue.engine.report import convergence

BAND = et.Band(400.0, 500.0, 1)  # one flat bin of 100 nm: power = 100 nm x L x (projected étendue)


def _fibre_filled_by_a_sphere():
    """A fibre (r = 1 mm, 10 deg) 1 m from an emitting sphere of radius 0.5 m (angular radius 30 deg):
    the sphere fills the acceptance cone, so a cone sample is L A Omega cos(theta), a smooth (linear)
    function of one uniform: no tail, and randomised quasi-random points converge faster than N^-1/2."""
    scene = et.Scene()
    scene.add(et.Sphere(0.5), et.emitter(1.0), et.translate(0.0, 0.0, -1.0))
    return scene, et.Fibre(1e-3, np.radians(10.0))


def test_smooth_integrand_falls_like_inverse_square_root_and_faster_with_rqmc(tmp_path):
    """Cone sampling of the sphere-filled fibre is asymptotic with and without RQMC; the plain slope
    holds -1/2 inside its 95 % interval and the RQMC slope's whole interval lies below -1/2 (for
    cos(theta) linear in one uniform, scrambled nets give about N^-3/2). Cone + RQMC is then the clear
    winner: its efficiency interval is clear of the plain one's. Plain forecasts grow as 1 / e^2 with
    ranges around them. The CSVs have a row per point, per strategy and per run, and the PNG is written."""
    scene, fibre = _fibre_filled_by_a_sphere()
    counts = [128, 256, 512, 1024, 2048]
    all_runs = convergence.runs(scene, fibre, counts, BAND, seed=128, strategies=("cone",))
    rows = {row["strategy"]: row for row in convergence.table(all_runs)}
    assert set(rows) == {"cone", "cone + RQMC"}
    for label, row in rows.items():
        assert row["status"] == "asymptotic", (label, row["reason"])
    plain, quasi = rows["cone"], rows["cone + RQMC"]
    assert plain["slope_low"] <= -0.5 <= plain["slope_high"]
    assert quasi["slope_high"] < -0.5
    assert not plain["recommended"] and quasi["recommended"]
    assert quasi["efficiency_low"] > plain["efficiency_high"]
    assert convergence.recommendation(list(rows.values())).startswith("recommended: cone + RQMC")
    for e in convergence.TARGETS:
        key = f"seconds_to_{e:g}"
        assert plain[f"{key}_low"] < plain[key] < plain[f"{key}_high"]
    assert plain["seconds_to_0.0001"] == pytest.approx(100.0 * plain["seconds_to_0.001"], rel=1e-12)
    paths = convergence.write(all_runs, list(rows.values()), tmp_path)
    assert all(p.stat().st_size > 0 for p in paths)
    with open(paths[0]) as f:
        assert len(list(csv.DictReader(f))) == 2 * len(counts)
    with open(paths[1]) as f:
        assert [r["strategy"] for r in csv.DictReader(f)] == list(rows)
    with open(paths[3]) as f:
        assert len(list(csv.DictReader(f))) == len(all_runs) == 2 * len(counts) * convergence.MIN_REPLICATES


def _mirror_and_tiny_source(p=0.01, contrast=10.0):
    """A fibre (r = 1 mm, 10 deg) above a dim emitting floor (L = 1 at z = -2, filling the cone), with a
    3 cm mirror disk at z = -0.5 tilted 45 deg that reflects the axis towards +x, where a tiny sphere
    of radiance ``contrast / p`` sits at (0.5, 0, -0.5), 45 deg off axis: seen only in the mirror.

    Reflected, the sphere (radius r_s) is a disk of angular radius ~r_s at 1 m on the axis, so a cone
    sample sees it with probability p ~ pi r_s^2 / Omega (Omega the cone's solid angle): r_s is chosen
    for ``p``. It then contributes contrast / p times the floor: the mean is ~90 % rare paths. A run
    of N samples is in the central-limit regime only once p N >> 1 (~20 hits): below, most replicates
    miss the source and one sample carries most of a run that does not.
    """
    theta = np.radians(10.0)
    omega = 2.0 * np.pi * (1.0 - np.cos(theta))
    scene = et.Scene()
    scene.add(et.Rectangle(4.0, 4.0), et.emitter(1.0), et.translate(0.0, 0.0, -2.0))
    scene.add(et.Disk(0.03), et.mirror(1.0), et.translate(0.0, 0.0, -0.5) @ et.rotate_y(np.pi / 4))
    scene.add(et.Sphere(np.sqrt(p * omega / np.pi)), et.emitter(contrast / p), et.translate(0.5, 0.0, -0.5))
    return scene, et.Fibre(1e-3, theta)


def test_heavy_tail_is_pre_asymptotic_at_small_n_and_not_at_large_n():
    """With p = 0.01: at N = 16 .. 256 (p N = 0.16 .. 2.6) every point is heavy-tailed (one sample
    carries more than MAX_PEAK_SHARE of a run) and the strategy is pre-asymptotic, with no forecast
    and the reason naming the heavy tail; at N = 4096 .. 65536 (p N = 41 .. 655) it is asymptotic
    with -1/2 inside its slope interval, and forecasts."""
    scene, fibre = _mirror_and_tiny_source()
    small = convergence.runs(scene, fibre, [16, 32, 64, 128, 256], BAND, seed=1, strategies=("cone",),
                             quasi_random=(False,))
    assert all(p.heavy_tailed for p in convergence.points(small))
    row = convergence.table(small)[0]
    assert row["status"] == "pre-asymptotic"
    assert row["seconds_to_0.01"] is None and not row["recommended"]
    assert "heavy tail at N = 16, 32, 64, 128, 256" in row["reason"]
    assert convergence.recommendation([row]).startswith("no recommendation")
    large = convergence.runs(scene, fibre, [4096, 8192, 16384, 32768, 65536], BAND, seed=1,
                             strategies=("cone",), quasi_random=(False,))
    assert not any(p.heavy_tailed for p in convergence.points(large))
    row = convergence.table(large)[0]
    assert row["status"] == "asymptotic" and row["asymptotic_from"] == 4096
    assert row["slope_low"] <= -0.5 <= row["slope_high"]
    assert row["seconds_to_0.01"] > 0 and row["recommended"]


def test_replicate_spread_matches_the_closed_form_error():
    """A fibre (r = 1 mm, half-angle 5 deg, uniform-cone sampling) at the origin looking down at an
    emitting rectangle (L = 1, 10 m x 10 m at z = -1) covering exactly the half-plane x >= 0 of its view.

    Derivation. A cone sample has weight w = A Omega cos(theta) with cos(theta) uniform on [c, 1]
    (c = cos 5 deg, Omega = 2 pi (1 - c)), and value v = dl L w 1[hit]. Mirroring x -> -x maps the
    uniform aperture disk and the uniform cone onto themselves, keeps theta and swaps hit and miss, so
    P(hit | theta) = 1/2 exactly (the rectangle reaches far beyond the 9 cm footprint). Hence
    E v = dl L G / 2 with G = E w = pi A (1 - c^2), E v^2 = (dl L A Omega)^2 (1 + c + c^2) / 6, and the
    relative variance per sample is v_rel = E v^2 / (E v)^2 - 1 = 8 (1 + c + c^2) / (3 (1 + c)^2) - 1
    (-> 1, the Bernoulli(1/2) value, as c -> 1). The relative standard error of one run of N samples
    is rho_N = sqrt(v_rel / N).

    Checked: sum over the points of (R - 1) m^2 / rho^2 lies in the 99 % interval of chi-square with
    n (R - 1) degrees of freedom (scipy); at least n - 1 of the n 95 % intervals contain rho (0.96
    probability if they are honest); the mean self-reported error mean(sigma_i) / |x_bar| is within 4 of
    its standard deviations of rho, sqrt(rho^2 / R + 1 / (2 N R)) relative (x_bar's own scatter, rho /
    sqrt(R), and the runs' variance estimates', about 1 / sqrt(2 N) each for these bounded values: 22 % at
    N = 64, 2.7 % at N = 4096); the efficiency interval contains 1 / (rho^2 N c),
    with c the measured seconds per sample; the pooled mean agrees with dl L G / 2.
    """
    c = np.cos(np.radians(5.0))
    scene = et.Scene()
    scene.add(et.Rectangle(10.0, 10.0), et.emitter(1.0), et.translate(5.0, 0.0, -1.0))
    fibre = et.Fibre(1e-3, np.radians(5.0))
    counts = [64, 128, 256, 512, 1024, 2048, 4096]
    all_runs = convergence.runs(scene, fibre, counts, BAND, seed=5, strategies=("cone",), quasi_random=(False,))
    v_rel = 8.0 * (1.0 + c + c * c) / (3.0 * (1.0 + c) ** 2) - 1.0
    pts = convergence.points(all_runs)
    rho = np.sqrt(v_rel / np.array([p.samples for p in pts]))
    r = convergence.MIN_REPLICATES
    statistic = float(np.sum((r - 1) * np.array([p.measured for p in pts]) ** 2 / rho**2))
    dof = len(pts) * (r - 1)
    assert stats.chi2.ppf(0.005, dof) < statistic < stats.chi2.ppf(0.995, dof), statistic
    covered = sum(p.measured_low <= e <= p.measured_high for p, e in zip(pts, rho))
    assert covered >= len(pts) - 1, covered
    for p, e in zip(pts, rho):
        assert p.reported == pytest.approx(e, rel=4.0 * np.sqrt(e**2 / r + 1.0 / (2.0 * p.samples * r)))
    row = convergence.table(all_runs)[0]
    assert row["status"] == "asymptotic"
    true_efficiency = 1.0 / (v_rel * pts[-1].seconds / pts[-1].samples)
    assert row["efficiency_low"] <= true_efficiency <= row["efficiency_high"]
    expected = 100.0 * np.pi * fibre.area * (1.0 - c * c) / 2.0
    values = np.array([run.value for run in all_runs])
    pooled_error = expected * np.sqrt(v_rel / sum(run.samples for run in all_runs))
    assert abs(values @ [run.samples for run in all_runs] / sum(run.samples for run in all_runs)
               - expected) < 4.0 * pooled_error


def _synthetic_runs(label, quasi, per_sample_rel, seconds_per_sample, seed):
    """Runs whose values are drawn normal with relative error per_sample_rel / sqrt(N) (numpy, not the
    engine): the report's statistics on a case whose truth is known exactly."""
    rng = np.random.default_rng(seed)
    out = []
    for n in (1024, 2048, 4096, 8192, 16384):
        for k in range(convergence.MIN_REPLICATES):
            value = 1.0 + per_sample_rel / math.sqrt(n) * rng.standard_normal()
            out.append(convergence.Run(label, quasi, n, k, value, per_sample_rel / math.sqrt(n),
                                       seconds_per_sample * n, 1e-3, 0.05))
    return out


def test_recommendation_needs_separated_efficiency_intervals():
    """Two plain strategies of equal cost: the same error per sample -> "no clear winner" (their
    efficiency intervals overlap); one with a third of the error (9x the efficiency) -> recommended."""
    same = _synthetic_runs("a", False, 1.0, 1e-6, 3) + _synthetic_runs("b", False, 1.0, 1e-6, 4)
    rows = convergence.table(same)
    assert all(r["status"] == "asymptotic" for r in rows) and not any(r["recommended"] for r in rows)
    verdict = convergence.recommendation(rows)
    assert verdict.startswith("no clear winner") and "a" in verdict and "b" in verdict
    apart = _synthetic_runs("a", False, 1.0, 1e-6, 3) + _synthetic_runs("b", False, 1.0 / 3.0, 1e-6, 4)
    rows = convergence.table(apart)
    assert [r["strategy"] for r in rows if r["recommended"]] == ["b"]
    for row, truth in zip(rows, (1.0, 9.0)):  # efficiency = 1 / (v_rel c) = 1e6 / v_rel, in its interval
        assert row["efficiency_low"] <= truth * 1e6 <= row["efficiency_high"]


def test_measured_error_and_its_interval_are_honest_on_normal_replicates():
    """2000 points of R = 8 normal values (numpy) with known relative error rho = 0.01: the mean of the
    measured m^2 is rho^2 (within 4 standard errors: m^2 is chi-square / k, sd sqrt(2 / k) rho^2 per
    point) and the 95 % chi-square interval contains rho in 95 % of the points (within 4 binomial
    standard errors, +/- 2 %)."""
    rng = np.random.default_rng(11)
    r, rho, count = convergence.MIN_REPLICATES, 0.01, 2000
    runs = [convergence.Run("a", False, 1000 + i, k, 1.0 + rho * rng.standard_normal(), rho, 1e-3)
            for i in range(count) for k in range(r)]
    pts = convergence.points(runs)
    m2 = np.array([p.measured for p in pts]) ** 2
    assert abs(m2.mean() / rho**2 - 1.0) < 4.0 * math.sqrt(2.0 / (r - 1) / count)
    coverage = np.mean([p.measured_low <= rho <= p.measured_high for p in pts])
    assert abs(coverage - 0.95) < 4.0 * math.sqrt(0.95 * 0.05 / count), coverage


def test_rqmc_that_falls_only_like_inverse_square_root_is_still_asymptotic():
    """RQMC "or faster": an RQMC strategy whose error falls exactly like N^-1/2 (synthetic normal runs)
    is asymptotic (its slope interval reaches -1/2), with forecasts and ranges around them."""
    row = convergence.table(_synthetic_runs("a", True, 1.0, 1e-6, 3))[0]
    assert row["status"] == "asymptotic" and row["slope_low"] <= -0.5 <= row["slope_high"]
    assert row["seconds_to_0.001_low"] < row["seconds_to_0.001"] < row["seconds_to_0.001_high"]


def test_zero_variance_strategy_is_recommended_without_a_fit():
    """A pixel inside a two-sided emitting sphere sees uniform radiance over its hemisphere: cosine
    sampling's weight pi A is constant, so every sample, and every replicate, reads 100 nm x L x pi A
    exactly; uniform sampling's weight 2 pi A cos(theta) varies (relative variance 1/3 per sample)."""
    scene = et.Scene()
    scene.add(et.Sphere(1.0), et.emitter(1.0, two_sided=True))
    pixel = et.Pixel(1e-3, 1e-3)
    runs = convergence.runs(scene, pixel, [64, 128, 256, 512], BAND, strategies=("cosine", "uniform"),
                            quasi_random=(False,))
    cosine, uniform = convergence.table(runs)
    assert cosine["status"] == "zero variance" and cosine["recommended"] and cosine["slope"] is None
    assert all(p.mean == pytest.approx(100.0 * np.pi * 1e-6, rel=1e-12)
               for p in convergence.points(runs) if p.label == "cosine")
    assert uniform["status"] != "zero variance" and not uniform["recommended"]
    assert convergence.recommendation([cosine, uniform]).startswith("recommended: cosine")


def test_chi_square_quantiles_and_log_spread_match_scipy():
    """The engine's own chi-square quantiles (no scipy in Blender) and sd(ln s) = sqrt(psi'(k/2)) / 2."""
    for dof in (1, 2, 7, 8, 35, 200):
        for p in (0.005, 0.025, 0.5, 0.975, 0.99):
            assert convergence.chi2_quantile(p, dof) == pytest.approx(stats.chi2.ppf(p, dof), rel=1e-9)
    for replicates in (2, 3, 8, 9, 64):
        expected = math.sqrt(special.polygamma(1, (replicates - 1) / 2.0)) / 2.0
        assert convergence.log_spread_sigma(replicates) == pytest.approx(expected, rel=1e-12)


def test_settings_out_of_range_are_refused_before_running():
    scene, fibre = _fibre_filled_by_a_sphere()
    with pytest.raises(ValueError, match="replicates must be an integer >= 8"):
        convergence.runs(scene, fibre, [64, 128, 256, 512], BAND, replicates=4)
    with pytest.raises(ValueError, match="strategies"):
        convergence.runs(scene, fibre, [64, 128, 256, 512], BAND, strategies=("cosine",))
    with pytest.raises(ValueError, match="points must be"):
        convergence.sample_counts(4096, points=3)
    with pytest.raises(ValueError, match="max_samples must be at least twice"):
        convergence.sample_counts(100, min_samples=64)
    assert convergence.sample_counts(4096, 64, 7) == [64, 128, 256, 512, 1024, 2048, 4096]
