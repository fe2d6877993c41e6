"""``--env`` runs as a plan (reproduce/run/env_run.py, cli.py): ``reproduce all --env`` and
``status --env``, ``config --describe --env``, and the env folder that says which keyword
arguments (``--set env.KEY=VALUE``) its runs were trained under. A 5-step toy env keeps the
``--quick`` runs to about a second each."""

import json
from pathlib import Path

import pytest

from reproduce.cli import main
from reproduce.run import env_run
from reproduce.run.describe import describe_env_run, factory_parameters
from reproduce.store.runfolder import ENV_RUNS, run_folder
from tests.test_any_env import Toy

RESULTS = Path(__file__).resolve().parents[1] / "results"
TOY = "tests.test_env_plan:toy"
SPREAD = "mpe2.simple_spread_v3:parallel_env"


def toy(steps: int = 5, tag: str = "a"):
    """The toy env of test_any_env with ``steps``-step episodes (``tag`` changes nothing)."""
    env = Toy()
    env.max_cycles = steps
    return env


def only_kwargs(**kwargs):
    return Toy(**kwargs)


def _all(root, *extra):
    return ["--env", TOY, "--quick", "--results", str(root), "--seeds", "0", *extra]


# ------------------------------------------------------------------ folders --------
def test_the_committed_env_run_keeps_its_folder_and_hash():
    folder = RESULTS / ENV_RUNS / "mpe2.simple_spread_v3.parallel_env" / "maddpg" / "seed0"
    stored = json.loads((folder / "config.json").read_text())
    want = stored.pop("config_hash")
    cfg = env_run.EnvRunConfig.from_dict(stored)
    assert cfg.env == {} and cfg.hash() == want == "bd6d952c28ab32f9"
    assert env_run.run_folder(RESULTS, cfg) == folder == run_folder(RESULTS, cfg)
    assert env_run.env_label({}) == ""


@pytest.mark.parametrize(
    ("kwargs", "label"),
    [
        ({"N": 4}, "@N=4"),
        ({"continuous_actions": True, "N": 4}, "@N=4,continuous_actions=true"),  # sorted
        ({"local_ratio": 0.25, "x": None, "y": -1e-05}, "@local_ratio=0.25,x=null,y=-1e-05"),
        ({"render_mode": "rgb_array"}, "@render_mode=rgb_array"),  # a safe string: bare
        ({"n": 1.0}, "@n=1.0"),
    ],
)
def test_env_label_is_readable_sorted_json(kwargs, label):
    assert env_run.env_label(kwargs) == label


def test_env_labels_differ_for_different_arguments_and_are_safe_names():
    """Every value a --set can give, and the ones that would read alike (a string 'true'
    beside true, 'NaN' beside NaN, 1 beside 1.0 beside true), get their own suffix; what
    cannot be written safely or is long is hashed, deterministically."""
    values = [4, 4.0, True, False, None, "true", "NaN", float("nan"), "a", "a b", "a,b=c",
              [1, 2], {"k": 1}, "x" * 100, -1, "4", "é"]  # fmt: skip
    labels = [env_run.env_label({"v": v}) for v in values]
    assert len(set(labels)) == len(values)
    labels += [env_run.env_label({"v": 1, "w": 2}), env_run.env_label({"v": "1,w=2"})]
    assert len(set(labels)) == len(labels)
    for label in labels:
        assert len(label) <= 1 + env_run.LABEL_MAX and all(
            c.isascii() and (c.isalnum() or c in "@_.+=,-") for c in label
        ), label
    hashed = env_run.env_label({"v": [1, 2]})
    assert hashed.startswith("@env-") and len(hashed) == 17
    assert env_run.env_label({"v": [1, 2]}) == hashed  # deterministic
    assert env_run.env_label({"v": "x" * 100}).startswith("@env-")
    assert env_run.env_label({"bad key": 1}).startswith("@env-")


def test_train_env_runs_with_other_arguments_get_their_own_folders(tmp_path, capsys):
    base = ["train", "--env", TOY, "--method", "maddpg", "--quick", "--results", str(tmp_path)]
    assert main(base) == 0
    assert main([*base, "--set", "env.steps=4"]) == 0
    assert main([*base, "--set", "env.steps=4", "--set", "env.tag=b"]) == 0
    out = [w for w in capsys.readouterr().out.split() if w.startswith(str(tmp_path))]
    root = tmp_path / ENV_RUNS
    assert out == [str(root / name / "maddpg" / "seed0") for name in
                   ("tests.test_env_plan.toy", "tests.test_env_plan.toy@steps=4",
                    "tests.test_env_plan.toy@steps=4,tag=b")]  # fmt: skip
    stored = json.loads((root / "tests.test_env_plan.toy@steps=4/maddpg/seed0/config.json")
                        .read_text())  # fmt: skip
    assert stored["env"] == {"steps": 4}


# ------------------------------------------------------------------ all, status --------
def test_all_env_trains_the_plan_resumably_and_status_reports_it(tmp_path, capsys):
    assert main(["status", *_all(tmp_path, "--set", "env.steps=4")]) == 0
    out = capsys.readouterr().out
    folder = tmp_path / ENV_RUNS / "tests.test_env_plan.toy@steps=4"
    assert out == f"env runs in {folder}/\nfinished 0, partial 0, not started 2\n"
    assert main(["all", *_all(tmp_path, "--set", "env.steps=4")]) == 0
    out = capsys.readouterr().out
    assert "env runs: 2 runs, 0 finished, 2 to train" in out
    for method in ("maddpg", "mptnce"):
        assert (folder / method / "seed0" / "manifest.json").exists()
        assert json.loads((folder / method / "seed0" / "config.json").read_text())["quick"]
    assert main(["all", *_all(tmp_path, "--set", "env.steps=4")]) == 0  # resumable: skips
    assert capsys.readouterr().out == "env runs: 2 runs, 2 finished, 0 to train\n"
    assert main(["status", *_all(tmp_path, "--set", "env.steps=4", "--seeds", "0-1")]) == 0
    out = capsys.readouterr().out
    assert "finished 2, partial 0, not started 2" in out and "mean wall time per run" in out
    # other keyword arguments: another folder, none of these runs
    assert main(["status", *_all(tmp_path, "--methods", "maddpg")]) == 0
    out = capsys.readouterr().out
    assert "toy/\n" in out and "finished 0, partial 0, not started 1" in out


def test_all_env_with_jobs_trains_in_the_process_pool(tmp_path, capsys):
    assert main(["all", *_all(tmp_path, "--set", "env.tag=pool", "--jobs", "2")]) == 0
    assert "env runs: 2 runs, 0 finished, 2 to train" in capsys.readouterr().out
    folder = tmp_path / ENV_RUNS / "tests.test_env_plan.toy@tag=pool"
    assert sorted(p.parts[-3] for p in folder.glob("*/seed0/manifest.json")) == [
        "maddpg", "mptnce"]  # fmt: skip


def test_status_env_names_partial_and_conflicting_runs_by_their_folder(tmp_path, capsys):
    from reproduce.run.config import quick

    cfg = quick(env_run.EnvRunConfig(experiment=TOY, method="mptnce", env={"steps": 4}))
    env_run.train(cfg, tmp_path, progress=False, stop_after=20)  # checkpoints every 16
    other = cfg.with_overrides({"method": "maddpg", "maddpg": {"gamma": 0.9}})
    env_run.train(other, tmp_path, progress=False)
    assert main(["status", *_all(tmp_path, "--set", "env.steps=4")]) == 0
    out = capsys.readouterr().out
    assert "finished 0, partial 1, not started 0, other config 1" in out
    assert "  partial: tests.test_env_plan.toy@steps=4/mptnce/seed0" in out
    assert ": tests.test_env_plan.toy@steps=4/maddpg/seed0" in out
    assert main(["all", *_all(tmp_path, "--set", "env.steps=4", "--methods", "mptnce")]) == 0
    assert "env runs: 1 runs, 0 finished, 1 to train" in capsys.readouterr().out
    assert json.loads((tmp_path / ENV_RUNS / "tests.test_env_plan.toy@steps=4/mptnce/"
                       "seed0/manifest.json").read_text())["resumes"] == 1  # fmt: skip


def test_paper_status_labels_are_as_before(tmp_path, capsys):
    folder = tmp_path / "runs" / "prediction" / "maddpg" / "seed0"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"config_hash": "0"}))
    args = ["status", "--results", str(tmp_path), "--seeds", "0", "--quick"]
    assert main(args) == 0
    assert capsys.readouterr().out == (
        "finished 0, partial 0, not started 3, other config 1\n"
        "  other config (not this plan's run; e.g. --quick differs): prediction/maddpg/seed0\n"
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["all", "--env", TOY, "--experiments", "prediction"],
         "all takes one of --experiments (a comma-separated subset of prediction,tracking) "
         "or --env MODULE:FACTORY, not both"),
        (["status", "--env", TOY, "--experiments", "tracking"], "status takes one of"),
        (["all", "--env", "tests.test_env_plan"], "--env must look like MODULE:FACTORY"),
        (["status", "--env", "nosuchmodule_xyz:env"], "cannot import 'nosuchmodule_xyz'"),
        (["all", "--env", "tests.test_env_plan:nope"], "has no callable 'nope'"),
        (["all", "--env", TOY, "--set", "env.nope=1"],
         "unexpected keyword argument 'nope' (from --set env.KEY=VALUE)"),
        (["all", "--env", TOY, "--methods", "dqn"],
         "--methods must be a comma-separated subset of ('maddpg', 'mptnce')"),
        (["config", "--env", TOY, "--experiment", "tracking"],
         "config takes one of --experiment (one of prediction, tracking, simple_tag, "
         "simple_world_comm) or --env MODULE:FACTORY, not both"),
        (["config", "--env", "nosuchmodule_xyz:env"], "cannot import 'nosuchmodule_xyz'"),
    ],
)  # fmt: skip
def test_bad_env_plans_are_refused_before_any_file(argv, message, tmp_path, capsys):
    results = [] if argv[0] == "config" else ["--quick", "--results", str(tmp_path)]
    try:
        rc = main([*argv, *results])
    except SystemExit as err:  # _choices
        rc, text = 2, str(err)
    else:
        text = capsys.readouterr().err
    assert rc == 2 and message in text
    assert not any(tmp_path.iterdir())


def test_eval_does_not_take_env(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--env", TOY])
    assert "unrecognized arguments: --env" in capsys.readouterr().err


# ------------------------------------------------------------------ config --describe --------
def test_config_describe_env_covers_every_field_and_the_factorys_arguments(capsys):
    assert main(["config", "--describe", "--env", SPREAD]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    for name in ("experiment", "method", "seed", "episodes", "env", "max_cycles", "window",
                 "eval_every", "eval_episodes", "final_scenes", "checkpoint_every", "quick",
                 "maddpg.gamma", "maddpg.optim.actor_lr", "mptnce.alpha"):  # fmt: skip
        assert any(line.startswith((f"{name} = ", f"{name}:")) for line in lines), name
    # every field has its docstring under it, as the paper runs' fields do
    assert "max_cycles = None\n    Steps per episode; None: the env's own" in out
    assert "experiment = 'mpe2.simple_spread_v3:parallel_env'\n    The env's factory" in out
    # mpe2's parallel_env(**kwargs) is followed to raw_env's signature
    assert f"env.N = 3\n    Keyword argument of {SPREAD} (int)" in out
    assert "env.continuous_actions = False" in out and "env.local_ratio = 0.5" in out
    assert "run: name = default" in lines[0]


def test_factory_parameters_of_plain_and_kwargs_only_factories():
    assert [(p.name, p.default) for p in factory_parameters(toy)] == [("steps", 5), ("tag", "a")]
    assert factory_parameters(only_kwargs) is None
    text = describe_env_run("tests.test_env_plan:only_kwargs")
    assert "env.*:\n    tests.test_env_plan:only_kwargs takes **kwargs and no signature" in text
    assert "env.steps = 5\n" in describe_env_run(TOY)
