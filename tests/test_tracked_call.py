"""tracked_call, the one helper of every tracked entry point: the call inside an MLflow run,
its numeric summary as metrics, its artifacts, and nothing logged with MLflow off.
"""

from __future__ import annotations

import json

import pytest
from omegaconf import open_dict

from giwt.recorded_run import pending_dir
from giwt.tracking import numeric_values, tracked_call


@pytest.fixture
def dcfg(cfg):
    """The tiny config with MLflow on, runs recorded (``logger.defer``) under tmp_path."""
    with open_dict(cfg):
        cfg.logger.enabled = True
        cfg.logger.defer = True
    return cfg


def _record(cfg) -> dict:
    [path] = pending_dir(cfg).glob("*.json")
    return json.loads(path.read_text())


def test_numeric_values_keep_ints_and_floats():
    """Bools, strings and nested values are left out; ints become floats."""
    summary = {"n": 3, "s": 1.5, "ok": True, "name": "x", "counts": {"a": 1}}
    assert numeric_values(summary) == {"n": 3.0, "s": 1.5}


def test_summary_metrics_and_artifacts(dcfg, tmp_path):
    """Params, tags, the summary's numeric values and the artifact reach the run."""
    note = tmp_path / "manifest.json"
    note.write_text("{}\n")
    summary = {"graphs": 4, "seconds": 0.5, "flag": False, "name": "ds"}
    result = tracked_call(
        dcfg, "data", "run-a", {"p": {"q": 1}}, {"step": "x"}, lambda: summary, artifacts=[note]
    )
    assert result is summary
    rec = _record(dcfg)
    assert rec["run_name"] == "run-a" and rec["status"] == "FINISHED"
    assert rec["params"] == {"p.q": "1"} and rec["tags"]["step"] == "x"
    assert [m[:2] for m in rec["metrics"]] == [["graphs", 4.0], ["seconds", 0.5]]
    assert rec["artifacts"] == ["manifest.json"]


def test_own_metrics_none_when_empty(dcfg):
    """A metrics function replaces the default; an empty result logs no metric."""
    tracked_call(dcfg, "eval", "run-b", None, None, lambda: {"n": 2}, metrics=lambda r: {})
    assert _record(dcfg)["metrics"] == []


def test_failed_call_is_a_failed_run(dcfg):
    """An exception ends the run as FAILED and reaches the caller; nothing else is logged."""
    with pytest.raises(RuntimeError, match="boom"):
        tracked_call(dcfg, "data", "run-c", None, None, _boom)
    rec = _record(dcfg)
    assert rec["status"] == "FAILED" and rec["metrics"] == [] and rec["artifacts"] == []


def test_logging_off_only_calls(cfg):
    """With ``logger.enabled`` false the call runs; metrics and artifacts are not looked at."""

    def never(result):
        raise AssertionError("metrics read with MLflow off")

    out = tracked_call(cfg, "data", "off", None, None, lambda: 7, never, ["/no/such/file"])
    assert out == 7 and not pending_dir(cfg).exists()


def _boom():
    raise RuntimeError("boom")
