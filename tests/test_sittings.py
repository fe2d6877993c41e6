"""Each sitting of a plan is recorded when it ends, finished, stopped or failed, in
``<results>/sittings.jsonl``: a protocol trained over several sittings has its wall time
measured by the pipeline (``reproduce/run/sittings.py``)."""

from __future__ import annotations

import signal

import pytest

from reproduce.protocol import EXPERIMENTS
from reproduce.run import launch, sittings, stopping
from reproduce.studies.protocol.plan import protocol

PLAN = protocol(EXPERIMENTS, ["maddpg"], [0, 1], True, {})  # 4 quick runs, 2 configs x 2 seeds


def test_each_sitting_is_recorded_when_it_ends(tmp_path, monkeypatch):
    trained = []

    def train_group(cfgs, root, in_process):
        trained.extend(cfgs)
        if len(trained) > 2:  # the second process: stopped at a checkpoint
            raise stopping.Stopped(signal.SIGINT)
        return [None] * len(cfgs)

    monkeypatch.setattr(launch, "call_group", train_group)
    with pytest.raises(KeyboardInterrupt):
        launch.run_all(PLAN, tmp_path, 1)
    monkeypatch.setattr(launch, "call_group", lambda cfgs, root, _: [None] * len(cfgs))
    assert launch.run_all(PLAN, tmp_path, 1) == 0  # nothing finished on disk: all again

    def broken(cfgs, root, _):
        raise RuntimeError("disk full")

    monkeypatch.setattr(launch, "call_group", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        launch.run_all(PLAN[:1], tmp_path, 1, label="calibration")

    stopped, done, failed = sittings.read(tmp_path)
    assert stopped["outcome"] == "stopped" and stopped["runs_finished"] == 2
    assert stopped["processes"] == [2, 2] and stopped["runs_to_train"] == 4
    assert done["outcome"] == "finished" and done["runs_finished"] == 4
    assert failed["outcome"] == "failed" and failed["label"] == "calibration"
    for s in (stopped, done, failed):
        assert s["wall_s"] >= 0 and s["started_utc"] <= s["ended_utc"]
        assert {"processor", "cpus", "commit", "kernels", "jobs"} <= set(s)
    (tmp_path / sittings.FILE).write_text(
        (tmp_path / sittings.FILE).read_text() + '{"torn": '
    )  # a line cut short by a crash is left out
    assert len(sittings.read(tmp_path)) == 3


def test_a_plan_with_nothing_to_train_records_no_sitting(tmp_path, monkeypatch):
    from reproduce.run import train

    monkeypatch.setattr(train, "prepare", lambda *a, **k: "finished")  # every run finished
    assert launch.run_all(PLAN, tmp_path, 1) == 0
    assert sittings.read(tmp_path) == []
