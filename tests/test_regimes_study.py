"""The regime study (benchmarks/regimes.py) on a smoke-sized cell: ``-j`` runs cells in
worker processes with the numbers a plain in-process call gives, the log resumes, and a
bad ``--cells`` pattern is one line."""

import json

import pytest

from benchmarks import regimes


def test_parallel_cells_equal_the_plain_call_and_resume(tmp_path, capsys):
    out = tmp_path / "regimes.md"
    argv = ["--trajectories", "10", "--seeds", "1", "-j", "2", "--out", str(out),
            "--cells", "pendulum: dt: 0.2"]
    regimes.main(argv)
    lines = [json.loads(x) for x in out.with_suffix(".jsonl").read_text().splitlines()]
    assert [r["cell"] for r in lines] == ["dt: 0.2"]
    text = out.read_text()
    assert "| pendulum | dt: 0.2 |" in text and "| pendulum | base |" not in text
    assert "Not run yet" not in text
    assert (tmp_path / "figures" / "regimes.png").stat().st_size > 0
    # the plain path: the same cell in this process
    st = dict(regimes.cells("pendulum", False))["dt: 0.2"]
    plain = regimes.cell_job("pendulum", "dt: 0.2", st, 10, 1)
    par = next(r for r in lines if r["cell"] == "dt: 0.2")
    assert plain["errors"] == par["errors"] and plain["variant"] == par["variant"]
    # resuming runs nothing: the log keeps its one line
    capsys.readouterr()
    regimes.main(argv)
    assert "CPU s" not in capsys.readouterr().out
    assert len(out.with_suffix(".jsonl").read_text().splitlines()) == 1
    # --report rewrites the table from the log alone, with a cell not run yet listed
    out.unlink()
    regimes.main(argv[:-1] + ["pendulum: dt: 0.2", "pendulum: base", "--report"])
    again = out.read_text()
    assert "| pendulum | dt: 0.2 |" in again and "Not run yet** (1 cells" in again
    assert "CPU s" not in capsys.readouterr().out


def test_unknown_cell_pattern_is_one_line(tmp_path):
    with pytest.raises(SystemExit, match="no cell matches --cells"):
        regimes.main(["--cells", "pendulum: nosuch", "--out", str(tmp_path / "r.md")])


def test_verdict_and_summary_follow_the_interval():
    assert regimes.verdict([-20.0, -22.0, -18.0]) == "better"
    assert regimes.verdict([20.0, 22.0, 18.0]) == "worse"
    assert regimes.verdict([-20.0, 25.0, -1.0]) == "inconclusive"
    assert regimes.verdict([-5.0]) == "one seed"
    assert regimes.verdict([0.0, 0.0, 0.0]) == "no change"
    rows = [{"task": "t", "cell": "a", "errors": {"single-step": [10.0, 10.0, 10.0],
                                                   "dad-paper": [10.0, 10.0, 10.0],
                                                   "dad": [5.0, 5.2, 4.8]}},
            {"task": "t", "cell": "b", "errors": {"single-step": [10.0, 10.0, 10.0],
                                                   "dad-paper": [8.0, 12.0, 9.0],
                                                   "dad": [2.0, 18.0, 9.0]}}]
    text = "\n".join(regimes.summary(rows))
    assert "**`dad`** against single-step, 2 cells: better in 1, worse in 0, inconclusive in 1" \
        in text
    assert "Inconclusive: t b (" in text
    assert "1 of 2 cells reach a half-width <= 10 points" in text


def test_compare_to_base_is_welchs_test_on_the_changes():
    from scipy import stats

    def cell(name, dad):
        return {"task": "t", "cell": name, "errors": {"single-step": [10.0] * len(dad),
                                                       "dad-paper": [10.0] * len(dad),
                                                       "dad": dad}}
    rows = [cell("base", [5.0, 5.5, 4.5]), cell("a: far", [9.0, 9.5, 8.5]),
            cell("b: near", [4.0, 6.5, 5.0])]
    out = {c["cell"]: c for c in regimes.compare_to_base(rows)}
    assert set(out) == {"a: far", "b: near"}
    far = out["a: far"]
    assert far["diff"] == pytest.approx(40.0) and far["verdict"] == "DaD helps less"
    ref = stats.ttest_ind([-10.0, -5.0, -15.0], [-50.0, -45.0, -55.0], equal_var=False)
    assert far["p"] == pytest.approx(ref.pvalue)
    assert far["lo"] > 0
    assert out["b: near"]["verdict"] == "not separated" and out["b: near"]["lo"] < 0
    text = "\n".join(regimes.summary(rows))
    assert "1 of 2 regimes differ from their task's base regime" in text
    assert "t a: far (DaD helps less, +40.0" in text
