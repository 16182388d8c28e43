"""The reproduction pipeline end to end on stored synthetic trials drawn from the paper's laws.

The store is filled beforehand with trials whose outcomes follow Eq. 1 (fig2) or Eq. 6 (fig3)
with the paper's parameters, at exactly the points the targets ask for; ``reproduce`` then finds
every trial stored, runs nothing, and its fits must give back the parameters the data were
drawn from.
"""

import csv
import math

import numpy as np
import pytest
from conftest import stored_trial
from scipy import stats

from cohesive_hopper import TrialResult, cli
from cohesive_hopper.analysis import master_pc, sigmoid, simulation_w_over_delta
from cohesive_hopper.campaigns.reproduce import plan
from cohesive_hopper.campaigns.store import ResultStore
from cohesive_hopper.campaigns.sweep import expand_grid
from cohesive_hopper.model import data

_trial = stored_trial


def _fill(db, target, prob, trials=100, seed=0):
    pl = plan(target, trials)
    rng = np.random.default_rng(seed)
    with ResultStore(db) as st:
        for pt in expand_grid(pl.base, pl.points):
            p = prob(pt)
            n = pt.params.droplets.n
            rows = []
            for i in range(trials):
                c = bool(rng.random() < p)
                s = int(rng.integers(0, n)) if c else n
                rows.append((i, _trial(i, c, s, n)))
            st.add(pt.key, "numpy", pt.values, pt.params, rows)


def _fits(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_fig2_pipeline_recovers_table1(tmp_path):
    t1 = data.load("table1_simulation")

    def prob(pt):
        i = int(np.argmin(np.abs(t1["phi_c"] - pt.params.interactions.phi_c)))
        return float(sigmoid(pt.params.gravity.g_s, t1["g0"][i], t1["b"][i]))

    out = tmp_path / "out"
    out.mkdir()
    _fill(out / "results.sqlite", "fig2", prob)
    assert (
        cli.main(["reproduce", "fig2", "--out", str(out), "--backend", "numpy", "--no-progress"])
        == 0
    )
    fits = _fits(out / "fig2_fits.csv")
    assert len(fits) == 4
    for f in fits:
        g0, e = float(f["g0"]), float(f["g0_err"])
        assert abs(g0 - float(f["paper_g0"])) < 4 * e, f
    # the counts follow Eq. 1 exactly, so the fits' binomial deviance is chi-squared(dof)
    dev, dof = sum(float(f["deviance"]) for f in fits), sum(int(f["dof"]) for f in fits)
    assert dof == 19 - 2 * 4
    assert stats.chi2.ppf(0.0005, dof) < dev < stats.chi2.ppf(0.9995, dof)
    rep = (out / "fig2_report.md").read_text()
    assert "binomial deviance / dof per phi_c" in rep
    assert "g0 (phi_c = 7.5e-05)" in rep and "ran 0 trials (1900 found stored)" in rep
    assert "QUICK" not in rep
    pytest.importorskip("matplotlib")
    assert (out / "fig2.png").stat().st_size > 1000


def test_fig3_pipeline_recovers_master_curve_C(tmp_path):
    def prob(pt):
        return float(master_pc(simulation_w_over_delta(pt.params), 0.69, N=190))

    out = tmp_path / "out"
    out.mkdir()
    _fill(out / "results.sqlite", "fig3", prob)
    assert (
        cli.main(["reproduce", "fig3", "--out", str(out), "--backend", "numpy", "--no-progress"])
        == 0
    )
    fits = [f for f in _fits(out / "fig3_fits.csv") if f["fit"] == "P_c"]
    same_unit = fits[0]
    assert "same unit" in same_unit["x"]
    C, e = float(same_unit["C"]), float(same_unit["C_err"])
    assert abs(C - 0.69) < 4 * e and e < 0.05
    # the literal reading halves x: a different C, and a worse fit of data made without it
    assert "literal" in fits[1]["x"] and float(fits[1]["C"]) > 2 * C
    assert float(fits[1]["statistic"]) > float(same_unit["statistic"]) + 10
    assert math.isfinite(float(fits[1]["C_err"]))
    # supp re-uses the same trials; Table 3's printed C column holds g0 values, and a C is
    # never set against them as if comparable (no bare difference in standard errors)
    args = ["reproduce", "supp", "--out", str(out), "--backend", "numpy", "--no-progress"]
    assert cli.main(args) == 0
    rows = [ln for ln in (out / "supp_report.md").read_text().splitlines() if "C from <s>" in ln]
    assert len(rows) == 4
    for ln in rows:
        cells = [c.strip() for c in ln.split("|")]
        assert cells[4][:1] not in ("+", "-") and "not comparable" in cells[5], ln


def test_reproduce_rejects_bad_input_before_work(tmp_path):
    assert cli.main(["reproduce", "fig2", "--trials", "0", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
    assert cli.main(["reproduce", "fig2", "--out", str(tmp_path / "a" / "b")]) == 2
    assert cli.main(["reproduce", "fig2", "--preset", "nope", "--out", str(tmp_path / "o")]) == 2
    bad = ["reproduce", "fig2", "--set", "numerics.dt=-1", "--out", str(tmp_path / "o")]
    assert cli.main(bad) == 2
    assert cli.main([*bad[:3], "bogus=1", *bad[4:]]) == 2
    assert not (tmp_path / "o").exists()


def test_plan_overrides_reach_every_point_but_not_the_scene():
    """Overrides change the numerics of every point; each point keeps its own w/d, phi_c, g_s."""
    pl = plan("fig3", 4, preset="fast", overrides={"numerics.dt": 1.5, "w_over_d": 9.0})
    assert pl.base.numerics.dt == 1.5 and plan("fig3", 4, preset="fast").base.numerics.dt != 1.5
    pts = list(expand_grid(pl.base, pl.points))
    assert {pt.params.numerics.dt for pt in pts} == {1.5}
    assert sorted({pt.params.hopper.w_over_d for pt in pts}) == sorted(
        {p["w_over_d"] for p in pl.points}
    )
    assert any("numerics.dt = 1.5" in n for n in pl.notes)


def test_sweep_and_export_commands(tmp_path, capsys):
    db, out_csv = tmp_path / "s.sqlite", tmp_path / "s.csv"
    sets = ["n=8", "numerics.dt=2.0", "solver=jacobi", "max_time=20.0", "fill_fraction=0.5"]
    argv = [
        "sweep",
        "--grid",
        "g_s=0.03,0.04",
        "--trials",
        "1",
        "--store",
        str(db),
        "--backend",
        "numpy",
        "--workers",
        "1",
        "--no-progress",
    ]
    for s in sets:
        argv += ["--set", s]
    assert cli.main(argv) == 0
    assert "ran 2" in capsys.readouterr().out
    assert cli.main(argv) == 0
    assert "ran 0 (0 clogged, 0 timeouts), 2 already stored" in capsys.readouterr().out
    assert cli.main(["export", str(db), str(out_csv)]) == 0
    rows = list(csv.DictReader(open(out_csv)))
    assert [r["point.g_s"] for r in rows] in (["0.03", "0.04"], ["0.04", "0.03"])
    assert cli.main(["sweep", "--grid", "bogus=1", "--trials", "1", "--store", str(db)]) == 2
    assert "unknown parameter 'bogus'" in capsys.readouterr().err


def test_published_check_uses_the_printed_numbers():
    from cohesive_hopper.campaigns.reproduce import published_check

    row = published_check()[2].split("|")
    # phi_c = 7.5e-5: delta(g0 = 0.008) from the printed delta(0.01) = 0.898 by delta ~ g^-1/2
    x_hand = 3.0 / (0.898 * math.sqrt(0.01 / 0.008))
    assert float(row[4]) == pytest.approx(x_hand, rel=3e-3)
    assert float(row[5]) == pytest.approx(
        1 - math.exp(-190 / math.expm1(0.69 * (x_hand**2 - 1))), abs=0.02
    )


def test_timeouts_are_reported_beside_p_c_never_dropped(tmp_path):
    """Trials that neither clogged nor emptied are counted in the points CSV, the fits CSV and
    the report's table, and a warning heads the report (issue #15, item 2)."""
    pl = plan("fig2", 10)
    out = tmp_path / "out"
    out.mkdir()
    with ResultStore(out / "results.sqlite") as st:
        for pt in expand_grid(pl.base, pl.points):
            n = pt.params.droplets.n
            rows = [(i, _trial(i, i % 2 == 0, 5 if i % 2 == 0 else n, n)) for i in range(3, 10)]
            for i in range(3):  # three timeouts per point
                r = _trial(i, False, 7, n)
                rows.append((i, TrialResult(**{**r.to_dict(), "status": "timeout"})))
            st.add(pt.key, "numpy", pt.values, pt.params, rows)
    argv = ["reproduce", "fig2", "--out", str(out), "--trials", "10", "--backend", "numpy"]
    assert cli.main(argv + ["--no-progress"]) == 0
    pts = _fits(out / "fig2_points.csv")
    assert len(pts) == 19 and all(int(p["timeouts"]) == 3 for p in pts)
    # P_c over the 7 trials that ended: clogs at i = 4, 6, 8
    assert all(float(p["P_c"]) == pytest.approx(3 / 7) for p in pts)
    fits = _fits(out / "fig2_fits.csv")
    assert sum(int(f["timeouts"]) for f in fits) == 57
    assert sum(int(f["trials"]) for f in fits) == 190
    rep = (out / "fig2_report.md").read_text()
    assert "WARNING: 57 of 190 trials timed out" in rep
    assert "| trials | clogs | timeouts | P_c |" in rep
    table = [ln for ln in rep.splitlines() if ln.startswith("| 3 |")]
    assert len(table) == 19 and all(ln.split("|")[8].strip() == "3" for ln in table)


@pytest.mark.parametrize("C,w", [(0.69, 3.0), (0.752, 3.0), (0.5, 4.5)])
def test_master_curve_sigmoid_is_eq6_at_its_midpoint_and_slope(C, w):
    # independent path: solve Eq. 6 for P_c = 1/2 numerically and take its slope by differences
    from scipy import optimize

    from cohesive_hopper.analysis.fits import master_pc
    from cohesive_hopper.campaigns.reproduce import master_curve_sigmoid

    d2g = 0.0108

    def pc(g: float) -> float:
        return float(master_pc(w * math.sqrt(g / d2g), C))

    g_half = optimize.brentq(lambda g: pc(g) - 0.5, 1e-4, 1.0, xtol=1e-14)
    h = 1e-6 * g_half
    slope = (pc(g_half + h) - pc(g_half - h)) / (2 * h)
    g0, b = master_curve_sigmoid(d2g, C, w)
    assert g0 == pytest.approx(g_half, rel=1e-9)
    assert b == pytest.approx(-1 / (4 * slope), rel=1e-6)
    # g0 scales with delta^2 g, b / g0 does not depend on it
    g0b, bb = master_curve_sigmoid(2 * d2g, C, w)
    assert g0b == pytest.approx(2 * g0) and bb / g0b == pytest.approx(b / g0)


def test_master_curve_table1_sets_table1_beside_the_master_curve():
    from cohesive_hopper.campaigns.reproduce import master_curve_table1

    rows = [r.split("|") for r in master_curve_table1()[2:]]
    assert len(rows) == 4
    # phi_c = 2e-4: delta^2 g from Table 2 is about 1.08^2 * 0.02 = 0.0233 (by hand), so
    # g0 = 0.0233 * (1 + ln(1 + 190 / ln 2) / 0.69) / 9, far above the printed 0.019
    row = rows[3]
    assert float(row[1]) == pytest.approx(2e-4)
    g0m = float(row[3])
    assert g0m == pytest.approx(
        1.08**2 * 0.02 * (1 + math.log1p(190 / math.log(2)) / 0.69) / 9, rel=0.02
    )
    assert float(row[4]) > 8  # standard errors of Table 1
    assert float(row[9]) == pytest.approx(0.114, abs=0.001)


def _fits_rows(shift_g0: float = 0.0, nan_b: bool = False):
    from cohesive_hopper.model import data

    t1 = data.load("table1_simulation")
    f2 = []
    for p, g0, ge, b, be in zip(
        t1["phi_c"], t1["g0"], t1["g0_err"], t1["b"], t1["b_err"], strict=True
    ):
        f2.append(
            {
                "phi_c_paper": p,
                "g0": g0 + shift_g0 * math.hypot(ge, ge),
                "g0_err": ge,
                "b": math.nan if nan_b else b,
                "b_err": be,
                "paper_g0": g0,
                "paper_g0_err": ge,
                "paper_b": b,
                "paper_b_err": be,
            }
        )
    d = "w/delta, delta in units of d (the same unit as w)"
    f3 = [
        {"fit": "P_c", "x": d, "C": 0.690, "C_err": 0.004, "statistic": 40, "dof": 47},
        {"fit": "s", "x": d, "C": 0.700, "C_err": 0.004, "statistic": 20, "dof": 19},
        {"fit": "P_c", "x": "literal reading, units of R", "C": 5.7, "C_err": 0.06},
    ]
    return f2, f3


def test_goal_check_counts_numbers_within_two_combined_errors():
    from cohesive_hopper.campaigns.reproduce import goal_check

    lines, ok = goal_check(*_fits_rows())
    assert ok and "g0 within 2 s.e.: 4 of 4; b: 4 of 4" in lines[-1]
    # the <s> fit's C is 0.010 from the P_c fit's, combined error 0.004 sqrt(2): 1.8 s.e.
    assert "| +1.8 | yes |" in lines[-3]
    lines, ok = goal_check(*_fits_rows(shift_g0=2.1))
    assert not ok and "g0 within 2 s.e.: 0 of 4; b: 4 of 4" in lines[-1]
    assert goal_check(*_fits_rows(shift_g0=1.9))[1]
    lines, ok = goal_check(*_fits_rows(nan_b=True))  # a failed fit is never within
    assert not ok and "b: 0 of 4" in lines[-1]
    f2, f3 = _fits_rows()
    f3[0]["C"] = 0.752  # the model's C: +12 combined s.e. from the paper's
    lines, ok = goal_check(f2, f3)
    assert not ok and "| C from P_c (Eq. 6) | all |" in lines[-4] and "| no |" in lines[-4]


def test_write_goals_reads_the_fits_csvs_of_a_reproduction_folder(tmp_path):
    import csv

    from cohesive_hopper.campaigns.reproduce import write_goals

    f2, f3 = _fits_rows(shift_g0=3.0)
    for name, rows in (("fig2", f2), ("fig3", f3)):
        keys = sorted({k for r in rows for k in r})
        with open(tmp_path / f"{name}_fits.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys, restval="")
            w.writeheader()
            w.writerows(rows)
    path, met = write_goals(tmp_path)
    assert not met and path == tmp_path / "goals.md"
    assert "g0 within 2 s.e.: 0 of 4; b: 4 of 4" in path.read_text()
