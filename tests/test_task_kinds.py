"""Task kinds are peers in one Registry: each names its schema and class, and says whether
it can be an environment; a task's kind is read without loading it."""

import pytest
from pydantic import BaseModel

from dadbench.errors import DadbenchError
from dadbench.tasks import TASK_KINDS, DynamicsTask, Task, VideoTask, get_task, load_task
from dadbench.tasks.task import task_kind


def test_every_kind_names_its_schema_and_class():
    assert TASK_KINDS.names()[:2] == ["dynamics", "video"]
    for name in TASK_KINDS.names():
        kind = TASK_KINDS.get(name)
        assert kind.name == name and kind.task_class.kind == name
        assert issubclass(kind.schema, BaseModel) and issubclass(kind.task_class, Task)


@pytest.mark.parametrize("tid,cls,env", [("pendulum-v0", DynamicsTask, True),
                                         ("flag-v0", VideoTask, False)])
def test_a_task_is_its_kinds_class_and_has_what_the_kind_has(tid, cls, env):
    task = get_task(tid)
    assert type(task) is cls and task_kind(task.path).environment is env
    assert hasattr(task, "observe") is env and hasattr(task, "controller") is env
    assert hasattr(task.spec, "cost") is env and hasattr(task.spec, "noise") is env
    d = task.describe()
    assert d["n_inputs"] == task.n_inputs and d["inputs"] == list(task.input_names)


def test_an_unknown_kind_is_one_line_naming_the_known_ones(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('id = "x-v0"\nkind = "audio"\nmodel = "pendulum.xml"\n')
    with pytest.raises(DadbenchError, match="key 'kind'.*video"):
        load_task(p)
