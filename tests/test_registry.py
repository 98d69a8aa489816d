"""The one registry shape (dadbench.registry.Registry) and the shared error helpers."""

from __future__ import annotations

import pytest
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from dadbench import registry as reg_mod
from dadbench.errors import DadbenchError, first_line, from_pydantic
from dadbench.registry import Registry


class _A:
    description = "the first"


class _B:
    pass


def test_register_get_describe_and_order():
    r = Registry("widget")
    r.register("a", _A)

    @r.register("b", description="the second")
    class B:  # noqa: N801
        pass

    assert r.get("a") is _A and r.get("b") is B
    assert r.names() == ["a", "b"] and list(r) == ["a", "b"] and len(r) == 2
    assert "a" in r and "c" not in r
    assert r.describe() == {"a": "the first", "b": "the second"}
    assert isinstance(r.build("a"), _A)


def test_duplicate_names_are_refused():
    r = Registry("widget")
    r.register("a", _A)
    with pytest.raises(ValueError, match="registered twice"):
        r.register("a", _B)


def test_unknown_name_is_one_line_with_close_matches():
    r = Registry("widget")
    r.register("alpha", _A)
    r.register("beta", _B)
    with pytest.raises(DadbenchError) as e:
        r.get("alpah")
    msg = str(e.value)
    assert "unknown widget 'alpah'" in msg and "did you mean 'alpha'" in msg
    assert "\n" not in msg


class _EP:
    def __init__(self, name, obj=None, exc=None):
        self.name, self._obj, self._exc = name, obj, exc

    def load(self):
        if self._exc:
            raise self._exc
        return self._obj


def test_plugins_join_broken_ones_are_kept_aside(monkeypatch):
    eps = [_EP("plug", _B), _EP("bad", exc=ImportError("no module named nowhere")),
           _EP("a", _B)]
    monkeypatch.setattr(reg_mod, "entry_points", lambda group: eps if group == "g" else [])
    r = Registry("widget", group="g")
    r.register("a", _A)
    assert r.get("a") is _A  # a built-in name wins over a plugin of that name
    assert r.get("plug") is _B
    assert r.names() == ["a", "plug"]
    assert r.broken() == {"bad": "ImportError: no module named nowhere"}
    assert r.describe()["bad"].startswith("(failed to load: ImportError")
    with pytest.raises(DadbenchError, match="'bad' failed to load .*fix or uninstall it"):
        r.get("bad")


def test_first_line():
    assert first_line(ValueError("one\ntwo")) == "one"
    assert first_line(ValueError("")) == "ValueError"
    assert first_line(ValueError("  "), "fallback") == "fallback"


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    rate: float = Field(gt=0)
    name: str = "x"


@pytest.mark.parametrize("raw, expect", [
    ({"rate": 1.0, "oops": 1}, "f.toml: unknown key 'policy.oops' for policy type 'p': remove it"),
    ({}, "f.toml: missing required key 'policy.rate' for policy type 'p': add it"),
    ({"rate": -1.0}, "f.toml: key 'policy.rate': Input should be greater than 0 (got -1.0)"),
])
def test_from_pydantic_names_file_key_and_fix(raw, expect):
    with pytest.raises(ValidationError) as e:
        _Spec.model_validate(raw)
    msg = str(from_pydantic(e.value, where="f.toml", prefix="policy.",
                            owner="policy type 'p'"))
    assert msg.startswith(expect), msg
    assert "\n" not in msg
