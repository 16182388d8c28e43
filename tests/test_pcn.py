"""The P_c(N) target end to end on stored synthetic trials drawn from known hazard laws.

The store is filled beforehand, at exactly the points the target asks for, with trials whose
clog hazard per droplet is a known function: of the droplets left L, of the fraction left L / N,
or a constant. ``reproduce pcn`` then finds every trial stored, runs nothing, and must name the
law the trials were drawn from, and its Eq. 6 must hold where the hazard is constant.
"""

import csv
import math

import numpy as np
import pytest
from conftest import stored_trial

from cohesive_hopper import cli
from cohesive_hopper.analysis import binned_hazard, sigmoid, simulate_avalanches
from cohesive_hopper.campaigns import pcn
from cohesive_hopper.campaigns.run_config import RunConfig
from cohesive_hopper.campaigns.store import ResultStore
from cohesive_hopper.campaigns.sweep import expand_grid

_trial = stored_trial


def _level(g: float) -> float:
    """The bulk hazard at g_s: an Eq. 1-like fall with g (3e-3 at 0.01, 7e-4 at 0.015), low
    enough that the trials of every N reach the late window."""
    return 0.004 * sigmoid(np.array([g]), 0.012, 0.002)[0] + 1e-4


def _hazard(law: str, n: int, g: float) -> np.ndarray:
    """Per-exposure hazard [n] of a hopper of n droplets: a late peak 6x the bulk at
    20 <= L < 40 droplets left ("left"), at the same fraction of N ("fraction"), or none."""
    L = n - np.arange(1, n + 1) + 1
    x = {"left": L, "fraction": L * pcn.REFERENCE_N / n, "constant": np.zeros(n)}[law]
    return _level(g) * np.where((x >= 20) & (x < 40), 6.0, 1.0)


def _fill(db, law: str, seed: int = 0) -> pcn.SizePlan:
    pl = pcn.plan()
    rng = np.random.default_rng(seed)
    with ResultStore(db) as st:
        for pts, trials in pl.groups:
            for pt in expand_grid(pl.base, pts):
                n, g = pt.params.droplets.n, pt.params.gravity.g_s
                av = simulate_avalanches(_hazard(law, n, g), trials, rng)
                rows = [
                    (i, _trial(i, bool(c), int(s), n))
                    for i, (s, c) in enumerate(zip(av.s, av.clogged, strict=True))
                ]
                st.add(pt.key, "numpy", pt.values, pt.params, rows)
    return pl


def _fits(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def _best(fits, g):
    rows = [f for f in fits if f["kind"] == "hazard_model" and math.isclose(float(f["g_s"]), g)]
    return min(rows, key=lambda f: float(f["aic_shared"]))


@pytest.mark.parametrize("law", ["left", "fraction"])
def test_pcn_names_the_coordinate_the_hazard_follows(tmp_path, law):
    _fill(tmp_path / "results.sqlite", law)
    out = pcn.reproduce_pcn(tmp_path, run=RunConfig(backend="numpy", progress=False))
    assert out.summary.ran == 0 and out.summary.skipped == out.summary.trials
    fits = _fits(out.fits_csv)
    for g in pcn.SCAN_G:
        best = _best(fits, g)
        assert best["model"] == law
        # the true law is not rejected against its per-N twin
        assert float(best["lr_p"]) > 0.001
    # the late window at N = 760, g_s = 0.015 (most trials reach it): the peak shows at a fixed
    # number left for "left", at the same fraction of N for "fraction", and not in the other
    (f,) = [
        f
        for f in fits
        if f["kind"] == "late_window" and f["N"] == "760" and math.isclose(float(f["g_s"]), 0.015)
    ]
    key, other = ("number", "fraction") if law == "left" else ("fraction", "number")
    assert float(f[f"{key}_lo"]) > 2 * float(f["bulk"])
    assert float(f[f"{other}_lo"]) < 2 * float(f["bulk"]) < 4 * float(f[f"{other}_hi"])
    text = out.report.read_text()
    assert "Life tables" in text and "Eq. 6" in text
    assert out.figure is not None and out.figure.stat().st_size > 10_000


def test_pcn_eq6_holds_for_a_constant_hazard(tmp_path):
    # the trials in a store of their own (run.store), the files in another folder
    store = tmp_path / "trials.sqlite"
    _fill(store, "constant", seed=3)
    run = RunConfig(backend="numpy", progress=False, store=store)
    out = pcn.reproduce_pcn(tmp_path / "out", run=run)
    assert out.summary.store == str(store) and out.report.parent == tmp_path / "out"
    assert not (tmp_path / "out" / "results.sqlite").exists()
    fits = _fits(out.fits_csv)
    eq6 = [f for f in fits if f["kind"] == "eq6"]
    assert len(eq6) == len(pcn.SIZES) * len(pcn.SCAN_G)
    for f in eq6:
        g, n = float(f["g_s"]), int(f["N"])
        h = _level(g)
        # the bulk hazard is the hazard the trials were drawn from
        assert abs(float(f["bulk_hazard"]) - h) < 4 * float(f["bulk_hazard_err"])
        # and Eq. 6 from the pooled bulk predicts the measured P_c of every N
        z = (float(f["P_c"]) - float(f["eq6_pooled"])) / math.hypot(
            float(f["P_c_err"]), float(f["eq6_pooled_err"])
        )
        assert abs(z) < 3.5, (g, n, z)
        assert float(f["eq6_pooled"]) == pytest.approx(-math.expm1(-n * h / (1 - h)), abs=0.05)
    # the sigmoid at each size is fitted; its b is finite and positive
    sig = [f for f in fits if f["kind"] == "sigmoid"]
    assert [int(f["N"]) for f in sig] == list(pcn.SIGMOID_SIZES)
    assert all(float(f["b"]) > 0 for f in sig)


def test_binned_hazard_likelihood_by_brute_force():
    """The model's log-likelihood is the binomial one summed exposure by exposure."""
    rng = np.random.default_rng(1)
    avs = [simulate_avalanches(np.full(n, 0.01), 50, rng) for n in (30, 60)]
    edges = [1, 10, 25, math.inf]
    for shared in (True, False):
        hz = binned_hazard(avs, "left", edges, shared=shared)
        ll = 0.0
        for m, av in enumerate(avs):
            R, d = av.at_risk()
            L = av.n - np.arange(1, av.n + 1) + 1
            for k in range(av.n):
                j = np.searchsorted(edges, L[k], side="right") - 1
                X = hz.exposures[:, j].sum() if shared else hz.exposures[m, j]
                E = hz.events[:, j].sum() if shared else hz.events[m, j]
                h = E / X
                ll += d[k] * math.log(h) if d[k] else 0.0
                ll += (R[k] - d[k]) * math.log1p(-h)
        assert hz.loglik == pytest.approx(ll, rel=1e-12)
    # every exposure falls in one bin: the exposures add up to the at-risk counts
    assert binned_hazard(avs, "left", edges).exposures.sum() == sum(
        a.at_risk()[0].sum() for a in avs
    )


def test_pcn_quick_runs_through_the_command_line_and_resumes(tmp_path, capsys):
    argv = ["reproduce", "pcn", "--quick", "--trials", "2", "--out", str(tmp_path)]
    argv += ["--workers", "1", "--no-progress", "--backend", "numba"]
    assert cli.main(argv) == 0
    first = capsys.readouterr().out
    assert "pcn:" in first and "ran 0 trials" not in first
    assert (tmp_path / "pcn_report.md").read_text().startswith("# P_c(N)")
    assert cli.main(argv) == 0
    assert "ran 0 trials" in capsys.readouterr().out


def test_pcn_plan_runs_the_sigmoid_at_its_own_trial_count():
    from cohesive_hopper.campaigns.pcn import plan

    (scan, n_scan), (extra, n_sig) = plan(trials=40).groups
    assert (n_scan, n_sig) == (40, 20)  # half the scan's by default
    (_, n_scan), (extra2, n_sig) = plan(trials=40, sigmoid_trials=7).groups
    assert (n_scan, n_sig) == (40, 7) and extra2 == extra
    # the sigmoid points are the ones the scan does not hold, at N = 190 and the largest N
    assert {p["n"] for p in extra} == {190, 760}
    assert not {(p["n"], p["g_s"]) for p in extra} & {(p["n"], p["g_s"]) for p in scan}
    with pytest.raises(ValueError, match="sigmoid_trials"):
        plan(sigmoid_trials=0)
