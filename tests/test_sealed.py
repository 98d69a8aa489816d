"""Sealed files (dadbench.fileio): the one checksummed, keyed format for a file dadbench
writes and later trusts. Every way a file can stop being what was written is detected."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dadbench.fileio import (
    BrokenSeal,
    read_sealed_json,
    read_sealed_npz,
    write_sealed_json,
    write_sealed_npz,
)


def test_json_roundtrip_and_every_defect(tmp_path):
    p = tmp_path / "e.json"
    body = {"best": {"sigma": 1.5, "alpha": 1e-4}, "table": [[0.1, 2]]}
    write_sealed_json(p, body, key="tune-1")
    assert read_sealed_json(p, key="tune-1") == body
    with pytest.raises(BrokenSeal, match="holds the result of key 'tune-1'"):
        read_sealed_json(p, key="tune-2")
    doc = json.loads(p.read_text())
    doc["body"]["best"]["alpha"] = -1.0
    p.write_text(json.dumps(doc))
    with pytest.raises(BrokenSeal, match="does not match its checksum"):
        read_sealed_json(p, key="tune-1")
    p.write_text(json.dumps(body))  # a plain, unsealed file
    with pytest.raises(BrokenSeal, match="no seal"):
        read_sealed_json(p, key="tune-1")
    p.write_text(p.read_text()[:10])
    with pytest.raises(BrokenSeal, match="unreadable"):
        read_sealed_json(p, key="tune-1")
    with pytest.raises(BrokenSeal, match="no such file"):
        read_sealed_json(tmp_path / "absent.json", key="tune-1")


def test_npz_roundtrip_and_every_defect(tmp_path):
    p = tmp_path / "f.npz"
    arrays = {"a.coef_": np.arange(6.0).reshape(3, 2), "s.n": np.asarray(3)}
    write_sealed_npz(p, arrays, key="fit-1")
    got = read_sealed_npz(p, key="fit-1")
    assert sorted(got) == sorted(arrays)
    for k, v in arrays.items():
        np.testing.assert_array_equal(got[k], v)
        assert got[k].dtype == v.dtype
    with pytest.raises(BrokenSeal, match="holds the result of key"):
        read_sealed_npz(p, key="fit-2")
    raw = bytearray(p.read_bytes())
    i = raw.find(np.float64(5.0).tobytes())  # flip one stored coefficient's bytes
    raw[i : i + 8] = np.float64(50.0).tobytes()
    p.write_bytes(bytes(raw))
    with pytest.raises(BrokenSeal):  # the zip's CRC or the seal catches it
        read_sealed_npz(p, key="fit-1")
    np.savez(p, **{"a.coef_": arrays["a.coef_"]})  # an npz without a seal
    with pytest.raises(BrokenSeal, match="no seal"):
        read_sealed_npz(p, key="fit-1")
    p.write_bytes(b"not a zip")
    with pytest.raises(BrokenSeal, match="unreadable"):
        read_sealed_npz(p, key="fit-1")


def test_the_same_content_gives_the_same_bytes(tmp_path):
    """Sealing is deterministic, so a sealed file's SHA-256 is reproducible."""
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    arrays = {"x": np.linspace(0, 1, 7)}
    write_sealed_npz(a, arrays, key="k")
    write_sealed_npz(b, arrays, key="k")
    assert a.read_bytes() == b.read_bytes()
