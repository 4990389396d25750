"""cache.cached_arrays: build once (with a notice), read after, rebuild what is damaged or invalid."""

import logging

import numpy as np

from thinkhead_native.cache import cached_arrays


def _counting_build(calls):
    def build():
        calls.append(1)
        return {"a": np.arange(5, dtype=np.int32)}

    return build


def test_built_once_with_a_notice_then_read(tmp_path, caplog):
    path, calls = tmp_path / "sub" / "x.npz", []
    with caplog.at_level(logging.WARNING, logger="thinkhead_native"):
        first = cached_arrays(path, _counting_build(calls), lambda z: z["a"].shape == (5,), "making x")
    assert calls == [1] and path.exists()
    assert [r.getMessage() for r in caplog.records] == [f"thinkhead-native: making x (once; kept in {path.parent})"]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="thinkhead_native"):
        again = cached_arrays(path, _counting_build(calls), lambda z: z["a"].shape == (5,), "making x")
    assert calls == [1] and not caplog.records
    np.testing.assert_array_equal(first["a"], again["a"])


def test_damaged_or_invalid_entries_are_made_again(tmp_path):
    path, calls = tmp_path / "x.npz", []
    path.write_bytes(b"PK\x03\x04 not a zip")
    cached_arrays(path, _counting_build(calls), lambda z: True, "making x")
    assert calls == [1]
    cached_arrays(path, _counting_build(calls), lambda z: z["a"].shape == (6,), "making x")  # stale shape
    assert calls == [1, 1]


def test_an_unwritable_cache_only_costs_the_time(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    calls = []
    out = cached_arrays(blocker / "x.npz", _counting_build(calls), lambda z: True, "making x")
    assert calls == [1] and out["a"].tolist() == [0, 1, 2, 3, 4]
