"""The learner registry: built-ins, variants, and third-party learners via entry points."""

import json
import sys
import textwrap

import numpy as np
import pytest
from _cli_helper import run_cli as _cli

from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.learners import (
    ENTRY_POINT_GROUP,
    DaD,
    SingleStep,
    available_learners,
    broken_learners,
    make_learner,
    register,
)
from dadbench.tasks import get_task

PLUGIN = textwrap.dedent('''
    from dadbench.learners import SingleStep


    class TinyPlugin(SingleStep):
        """A throwaway third-party learner."""

        name = "tiny-plugin"
        description = "a throwaway plugin learner from an installed dist"
''')


@pytest.fixture
def plugin_dist(tmp_path, monkeypatch):
    """A real (tiny) installed distribution on sys.path, with an entry_points.txt."""
    site = tmp_path / "site"
    pkg = site / "dadbench_tiny_plugin"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(PLUGIN)
    info = site / "dadbench_tiny_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: dadbench-tiny-plugin\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\n"
        "tiny-plugin = dadbench_tiny_plugin:TinyPlugin\n"
        "broken-plugin = dadbench_no_such_module:Nope\n"
        "single-step = dadbench_tiny_plugin:TinyPlugin\n")  # may not shadow a built-in
    monkeypatch.syspath_prepend(str(site))
    yield site
    sys.modules.pop("dadbench_tiny_plugin", None)




def test_entry_point_learner_is_discovered_and_fits(plugin_dist):
    learners = available_learners()
    assert "tiny-plugin" in learners
    cls = learners["tiny-plugin"]
    assert cls.__module__ == "dadbench_tiny_plugin" and issubclass(cls, SingleStep)
    assert learners["single-step"] is SingleStep  # a built-in name wins
    ds = generate(get_task("pendulum"), seed=0, trajectories=12)
    est = make_learner("tiny-plugin", base_params={"n_features": 20}).fit(
        ds.part("train"), ds.part("val"))
    assert np.all(np.isfinite(est.simulate(ds.part("test")).states))


def test_broken_plugin_is_listed_not_fatal(plugin_dist):
    learners = available_learners()
    assert "failed to load" in learners["broken-plugin"].description
    with pytest.raises(DadbenchError, match="broken-plugin"):
        make_learner("broken-plugin")


def test_list_shows_every_learner_with_one_line(plugin_dist, capsys):
    code, out, _ = _cli(["list", "--json"], capsys)
    assert code == 0
    listed = json.loads(out)["learners"]
    assert set(listed) == set(available_learners())
    assert listed["tiny-plugin"] == "a throwaway plugin learner from an installed dist"
    assert all(d and "\n" not in d for d in listed.values())
    code, out, _ = _cli(["list"], capsys)
    for name in ("single-step", "dad", "lagged-error", "bptt", "dad-paper",
                 "single-step-ms", "tiny-plugin"):
        assert any(line.split()[:1] == [name] for line in out.splitlines()), name


def test_plugin_runs_from_the_cli(plugin_dist, tmp_path, capsys):
    code, out, err = _cli(["run", "-t", "pendulum", "-l", "tiny-plugin", "-k", "12", "--json",
                           "--out", str(tmp_path), "--base-param", "n_features=20"], capsys)
    assert code == 0, err
    assert json.loads(out)["learner"] == "tiny-plugin"


def test_without_the_dist_there_is_no_plugin():
    assert "tiny-plugin" not in available_learners()


def test_variants_are_their_parents_with_other_defaults():
    from dadbench.learners.variants import SingleStepMS, make_variant

    assert issubclass(SingleStepMS, SingleStep)
    assert make_learner("single-step-ms").tune == "multi-step-val"
    assert set(SingleStepMS._get_param_names()) == set(SingleStep._get_param_names())
    assert make_learner("single-step-ms", tune="one-step-cv").tune == "one-step-cv"
    with pytest.raises(TypeError):
        SingleStepMS(no_such_param=1)
    first = make_variant(DaD, "dad-x0-test", "x_0 only", qualname="DaDX0Test",
                         starts="first", horizon=None)()
    assert (first.starts, first.horizon, first.truncate) == ("first", None, None)
    assert set(type(first)._get_param_names()) == set(DaD._get_param_names())


def test_unknown_learner_parameter_is_one_line_error():
    with pytest.raises(DadbenchError, match="has no parameter 'horizn'"):
        make_learner("dad", horizn=3)


def test_broken_plugins_are_reported_by_name(plugin_dist):
    broken = broken_learners()
    assert set(broken) == {"broken-plugin"} and "ModuleNotFoundError" in broken["broken-plugin"]
    assert "broken-plugin" in available_learners()  # listed, with its error as description


def test_a_registered_name_is_an_id():
    with pytest.raises(ValueError, match="registered twice"):
        register(DaD)
