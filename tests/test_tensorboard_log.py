"""TensorBoard logging (reproduce/run/tensorboard_log.py): a ``--quick`` run's event files
hold the tables' team curves, learn statistics, evaluations and times; logging on or off
gives byte-identical run files; a resumed run's board holds each window once."""

import os

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from reproduce.analysis import metrics
from reproduce.cli import main
from reproduce.run import tensorboard_log
from reproduce.run.config import ExperimentConfig, quick
from reproduce.run.train import train
from reproduce.store.runfolder import load_learn, load_run

TRAIN = ["train", "--experiment", "prediction", "--method", "mptnce", "--seed", "1", "--quick"]
RUN = ("runs", "prediction", "mptnce", "seed1")
FILES = ("config.json", "returns.npz", "learn.npz", "eval.json", "policy_mid.pt",
         "policy_final.pt", "checkpoint_final.pt")  # fmt: skip


def scalars(path) -> dict[str, list[tuple[int, float]]]:
    ea = EventAccumulator(str(path))
    ea.Reload()
    return {t: [(e.step, e.value) for e in ea.Scalars(t)] for t in ea.Tags()["scalars"]}


@pytest.fixture(scope="module")
def on_off(tmp_path_factory):
    """The same --quick run with logging on (the default) and with --no-tensorboard."""
    on, off = tmp_path_factory.mktemp("on"), tmp_path_factory.mktemp("off")
    assert main([*TRAIN, "--results", str(on)]) == 0
    assert main([*TRAIN, "--results", str(off), "--no-tensorboard"]) == 0
    return on, off


def test_logging_on_and_off_give_byte_identical_runs(on_off):
    on, off = on_off
    for name in FILES:
        assert on.joinpath(*RUN, name).read_bytes() == off.joinpath(*RUN, name).read_bytes(), name
    assert not (off / "tb").exists() and tensorboard_log.enabled()  # the flag's scope ended
    flags = [json_field(r.joinpath(*RUN, "manifest.json"), "tensorboard") for r in on_off]
    assert flags == [True, False]


def json_field(path, key):
    import json

    return json.loads(path.read_text())[key]


def test_event_files_hold_the_tables_team_curves(on_off):
    on, _ = on_off
    board = on / "tb" / os.path.join(*RUN)
    assert list(board.glob("events.out.tfevents.*"))
    got = scalars(board)
    run = load_run(on.joinpath(*RUN))
    window = json_field(on.joinpath(*RUN, "config.json"), "window")
    for name, curve in metrics.team_curves(run).items():
        means = metrics.window_means(curve, window)
        ends = metrics.window_ends(means.size, window)
        assert [s for s, _ in got[f"curves/{name}"]] == ends.tolist()
        np.testing.assert_array_equal([v for _, v in got[f"curves/{name}"]],
                                      means.astype(np.float32))  # fmt: skip
    learn = load_learn(on.joinpath(*RUN))
    for column in ("critic_loss", "q_mean_detection", "own_critic_loss_interference"):
        steps = [s for s, _ in got[f"learn/{column}"]]
        first = steps[0]
        rows = (learn["episode"] >= first - window) & (learn["episode"] < first)
        assert got[f"learn/{column}"][0][1] == pytest.approx(learn[column][rows].mean(), rel=1e-6)
    final = json_field(on.joinpath(*RUN, "eval.json"), "final")
    assert got["eval_final/mean_return/overall"] == [
        (run.returns.shape[0], pytest.approx(final["mean_return"]["overall"], rel=1e-6))
    ]
    assert "eval/prediction/successes/all_in_box" in got
    assert [s for s, _ in got["time/wall_s"]] == ends.tolist()
    assert all(v > 0 for _, v in got["time/episodes_per_s"])


def test_a_resumed_run_logs_each_window_once(tmp_path):
    """A sitting that logged windows past its last checkpoint (killed before the next one):
    the resumed sitting's writer purges them, so each window shows once."""
    cfg = quick(ExperimentConfig(experiment="tracking", method="maddpg", seed=5))
    folder = train(cfg, tmp_path, progress=False, stop_after=20)  # checkpoint at 20
    at_20 = (folder / "resume.pt").read_bytes()
    train(cfg, tmp_path, progress=False, stop_after=12)  # logs windows 24 and 32
    (folder / "resume.pt").write_bytes(at_20)  # as if killed before its checkpoint at 32
    train(cfg, tmp_path, progress=False)
    got = scalars(tmp_path / "tb" / "runs" / "tracking" / "maddpg" / "seed5")
    curve = metrics.team_curves(load_run(folder))["overall"]
    means = metrics.window_means(curve, cfg.window).astype(np.float32)
    assert got["curves/overall"] == list(
        zip(metrics.window_ends(means.size, cfg.window).tolist(), means.tolist(), strict=True)
    )


def test_d28_red_interference_sums_only_the_red_agents():
    names = ["detector_0", "interferer_0", "purple_0"]
    teams = ["detection", "interference", "interference"]
    red = tensorboard_log.d21_members(names, teams, red_only=True)
    assert red["interference"].tolist() == [False, True, False]
    assert red["overall"].tolist() == [True, True, False]
    assert tensorboard_log.d21_members(names, teams, False)["overall"].all()


def test_environment_variable_turns_it_off(monkeypatch):
    monkeypatch.setenv(tensorboard_log.ENV_VAR, "0")
    assert not tensorboard_log.enabled()
    with tensorboard_log.setting(True):
        assert tensorboard_log.enabled()
    assert os.environ[tensorboard_log.ENV_VAR] == "0"
