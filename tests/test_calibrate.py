"""The calibration campaign on synthetic outcomes of known g0 and b: its profile over a, its plan,
its store and its command line (the statistics it uses: ``test_table_fits.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper.analysis import sigmoid
from cohesive_hopper.analysis.table_fits import table1
from cohesive_hopper.campaigns import calibrate as cal
from cohesive_hopper.campaigns.calibrate import fits as cal_fits
from cohesive_hopper.campaigns.run_config import RunConfig

PHI = (7.5e-5, 1e-4, 1.5e-4, 2e-4)
G = {p: sorted(g for q, g in cal.plan(a_values=[0.046]).fig2 if q == p) for p in PHI}


def _outcomes(g0: dict, b: dict, trials: int, rng: np.random.Generator) -> dict:
    """{(phi, g): (clogs, trials)} drawn from Eq. 1 with the given g0, b per phi."""
    out = {}
    for p in PHI:
        for g in G[p]:
            out[(p, g)] = (int(rng.binomial(trials, sigmoid(np.array(g), g0[p], b[p]))), trials)
    return out


def test_profile_over_a_recovers_a_known_range(monkeypatch):
    # a synthetic world where g0 grows and b shrinks with the range, passing through the
    # paper's Table 1 at a* = 0.07: the profile must find a* within its error
    rng = np.random.default_rng(2)
    paper = table1()
    a_star = 0.07
    outcomes = {}
    for a in (0.02, 0.035, 0.05, 0.07, 0.1, 0.14, 0.2):
        r = a / a_star
        g0 = {p: paper[p][0] * r**0.2 for p in PHI}
        b = {p: paper[p][2] * 2.5 * r**-0.3 for p in PHI}
        cand = cal.Candidate(a=a, kT=1.0, factor=1.0, chi2_t2=0.0)
        outcomes[cand] = _outcomes(g0, b, 800, rng)
    # the reference is the synthetic world at a*: Table 1's g0 and 2.5 x its b

    def fake_table1(scale=1.0):
        return {p: (paper[p][0], paper[p][1], paper[p][2] * 2.5, paper[p][3]) for p in PHI}

    monkeypatch.setattr(cal_fits, "table1", fake_table1)  # where analyse reads it
    results, a_est, f_est = cal.analyse(outcomes, t2_weight=0.0)
    assert f_est is None
    assert a_est.bracketed
    assert a_est.value - 3 * a_est.err_lo <= a_star <= a_est.value + 3 * a_est.err_hi
    assert len(cal.profile_table(results)) == 7


def test_quick_plan_and_validation():
    pl = cal.plan(quick=True)
    assert pl.quick and pl.scale == 3.0
    assert len(pl.points()) == len(pl.candidates) * 19
    assert all(pt["calibration"] == "custom" for pt in pl.points())
    assert "NOT the calibration" in pl.notes[0]
    free = cal.plan(a_values=[0.1], kt="free", force_factors=[0.6, 1.0])
    assert [c.factor for c in free.candidates] == [0.6, 1.0]
    from cohesive_hopper.model.cohesion import cohesion_force
    from cohesive_hopper.model.params import Interactions

    f = [
        cohesion_force(Interactions(a=c.a, kT=c.kT, phi_c=1e-4, calibration="custom"))
        for c in free.candidates
    ]
    assert f[0] / f[1] == pytest.approx(0.6, rel=1e-9)
    with pytest.raises(ValueError, match="kt must be one of"):
        cal.plan(kt="fixed")
    with pytest.raises(ValueError, match="a must lie in"):
        cal.plan(a_values=[0.9])
    with pytest.raises(ValueError, match="trials must be"):
        cal.plan(trials=0)


def test_collect_reads_each_candidate_point_from_the_store(tmp_path):
    from cohesive_hopper import TrialResult
    from cohesive_hopper.campaigns.store import ResultStore
    from cohesive_hopper.campaigns.sweep import expand_grid

    pl = cal.plan(a_values=[0.046, 0.1], quick=True, trials=3)
    pts = expand_grid(pl.base, pl.points())
    assert len({p.key for p in pts}) == len(pts)  # every candidate is its own point

    def res(i, clogged):
        n = pl.base.droplets.n
        return TrialResult(
            seed=i, status="clogged" if clogged else "empty", clogged=clogged,
            avalanche=3 if clogged else n, left=n - 3 if clogged else 0,
            exit_times=np.arange(3 if clogged else n, dtype=float), settle_time=1.0,
            discharge_time=2.0, settle_steps=1, discharge_steps=2, wall_time=0.0,
        )  # fmt: skip

    with ResultStore(tmp_path / "s.sqlite") as db:
        for j, pt in enumerate(pts):
            k = j % 4  # clogs at this point
            db.add(pt.key, "numpy", pt.values, pt.params, [(i, res(i, i < k)) for i in range(3)])
        out = cal.collect(db, pl, "numpy")
    assert list(out) == pl.candidates
    flat = [v for c in pl.candidates for v in out[c].values()]
    assert flat == [(min(j % 4, 3), 3) for j in range(len(pts))]
    # keys are (unscaled phi_c, scaled g_s)
    first = next(iter(out[pl.candidates[0]]))
    assert first == (pl.fig2[0][0], pytest.approx(pl.fig2[0][1] * pl.scale))


def test_cli_calibrate_refuses_bad_input_before_any_work(tmp_path, capsys):
    from cohesive_hopper import cli

    assert cli.main(["calibrate", "--quick", "--a", "0.9", "--out", str(tmp_path / "c")]) == 2
    assert "a must lie in" in capsys.readouterr().err
    assert cli.main(["calibrate", "--quick", "--a", "x", "--out", str(tmp_path / "c")]) == 2
    assert "--a must be comma-separated numbers" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_cli_calibrate_runs_the_fast_preset_by_default_and_says_so(capsys):
    from cohesive_hopper import cli

    ap = cli.build_parser()
    assert ap.parse_args(["calibrate"]).preset == "fast"
    for target, preset in (("fig2", "paper"), ("all", "paper"), ("pcn", "fast")):
        given = ap.parse_args(["reproduce", target]).preset
        assert cli.reproduce_preset(target, given) == preset
    assert (
        cli.reproduce_preset("pcn", ap.parse_args(["reproduce", "pcn", "--preset", "rl"]).preset)
        == "rl"
    )
    with pytest.raises(SystemExit):
        ap.parse_args(["calibrate", "--help"])
    assert "parameter preset (default: fast)" in capsys.readouterr().out


def test_table1_estimate_is_the_parabola_through_the_table1_part():
    # Table 1 alone: the parabola through its lowest grid points finds u1
    a = np.array([0.01, 0.02, 0.046, 0.1, 0.2])
    t1 = 40.0 * (np.log(a) - math.log(0.03)) ** 2
    res = [
        cal.CandidateResult(cal.Candidate(x, 1.0, 1.0, 0.0), [], float(c), float(c), 8)
        for x, c in zip(a, t1, strict=True)
    ]
    assert cal.table1_estimate(res).value == pytest.approx(0.03, rel=1e-6)


def test_binomial_deviance_is_twice_the_log_likelihood_ratio():
    from scipy import stats

    from cohesive_hopper.analysis import binomial_deviance

    k, n, p = (
        np.array([0, 3, 50, 100]),
        np.array([100, 100, 100, 100]),
        np.array([0.01, 0.05, 0.4, 0.99]),
    )
    sat = stats.binom.logpmf(k, n, k / n).sum()
    assert binomial_deviance(k, n, p) == pytest.approx(
        2 * (sat - stats.binom.logpmf(k, n, p).sum())
    )


def test_deviance_against_table1_tells_the_papers_world_from_a_shifted_one():
    rng = np.random.default_rng(5)
    paper = table1()
    same = _outcomes({p: paper[p][0] for p in PHI}, {p: paper[p][2] for p in PHI}, 100, rng)
    shifted = _outcomes(
        {p: 1.2 * paper[p][0] for p in PHI}, {p: paper[p][2] for p in PHI}, 100, rng
    )
    c = cal.Candidate(a=0.05, kT=0.5, factor=1.0, chi2_t2=0.0)
    d = cal.Candidate(a=0.06, kT=0.5, factor=1.0, chi2_t2=0.0)
    res, _, _ = cal.analyse({c: same, d: shifted}, t2_weight=0.0)
    r_same, r_shift = sorted(res, key=lambda r: r.candidate.a)
    assert r_same.points == r_shift.points == 19
    # the paper's own world: chi2 with 19 dof; g0 20 % higher is far outside it
    assert r_same.deviance_t1 < 43.8  # chi2(19) 99.9 % point
    assert r_shift.deviance_t1 > 200


def test_calibrate_runs_on_a_dask_scheduler_and_resumes_locally(tmp_path, dask_cluster):
    out = tmp_path / "cal"
    kw = {"a_values": [0.046], "trials": 2, "quick": True}
    run = RunConfig(backend="numba", progress=False, scheduler=dask_cluster.scheduler_address)
    first = cal.calibrate(out, run=run, **kw)
    assert first.summary.ran == 38 and first.summary.skipped == 0
    table = first.table.read_text()
    # the same call on the local pool finds every trial stored and writes the same profile
    again = cal.calibrate(out, run=RunConfig(backend="numba", progress=False, max_workers=1), **kw)
    assert again.summary.ran == 0 and again.summary.skipped == 38
    assert again.table.read_text() == table
    assert "NOT the calibration" in again.report.read_text()
    # one candidate whose Eq. 1 fits fail at 2 trials: nothing to estimate, and it says so
    assert not again.a.bracketed and again.a.note in ("no finite chi2", "fewer than 3 grid points")
