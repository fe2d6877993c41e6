"""``reproduce train --env MODULE:FACTORY`` (reproduce/run/env_run.py, any_env.py): a few
hundred episodes on two mpe2 scenes, one with continuous and one with discrete (and mixed)
actions; the run folder, its reading by the analysis, resuming bit for bit, TensorBoard,
and the refusal of what the learner cannot drive."""

import json

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo import ParallelEnv

from reproduce.analysis import metrics
from reproduce.cli import main
from reproduce.run import env_run
from reproduce.store.runfolder import load_learn, load_run
from reproduce.studies.env_runs.curves import draw_all

SPREAD = "mpe2.simple_spread_v3:parallel_env"
SPEAKER = "mpe2.simple_speaker_listener_v4:parallel_env"
SHORT = ["episodes=300", "window=50", "eval_every=100", "checkpoint_every=100"]
FILES = ("config.json", "returns.npz", "learn.npz", "eval.json", "policy_mid.pt",
         "policy_final.pt", "checkpoint_final.pt", "manifest.json")  # fmt: skip


def _sets(*items):
    return [x for item in items for x in ("--set", item)]


@pytest.fixture(scope="module")
def spread(tmp_path_factory):
    """300 episodes of MPT-NCE on simple_spread with continuous Box(0, 1, (5,)) actions."""
    root = tmp_path_factory.mktemp("spread")
    argv = ["train", "--env", SPREAD, "--method", "mptnce", "--quick", "--results", str(root),
            *_sets(*SHORT, "env.continuous_actions=true", "env.N=2")]  # fmt: skip
    assert main(argv) == 0
    env = "mpe2.simple_spread_v3.parallel_env@N=2,continuous_actions=true"  # env_run.env_label
    return root, root / "env_runs" / env / "mptnce" / "seed0"


def test_continuous_run_folder_is_a_run_the_analysis_reads(spread):
    root, folder = spread
    for name in FILES:
        assert (folder / name).stat().st_size > 0, name
    assert not (folder / "resume.pt").exists()
    cfg = json.loads((folder / "config.json").read_text())
    assert cfg["env"] == {"continuous_actions": True, "N": 2} and cfg["experiment"] == SPREAD
    stored = cfg.pop("config_hash")
    assert env_run.EnvRunConfig.from_dict(cfg).hash() == stored
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["status"] == "finished" and manifest["learn_rounds"] > 100
    assert manifest["env_package"] == {"module": "mpe2", "distribution": "mpe2",
                                       "version": "1.1.1"}  # fmt: skip
    run = load_run(folder)
    assert run.returns.shape == (300, 2) and run.agent_names == ["agent_0", "agent_1"]
    assert run.teams == ["interference"] * 2  # store.runfolder.teams_of: not a chaser
    curves = {k: metrics.window_means(v, 50) for k, v in metrics.team_curves(run).items()}
    assert curves["overall"].shape == (6,) and np.isfinite(curves["overall"]).all()
    learn = load_learn(folder)
    assert np.isfinite(learn["critic_loss_interference"]).all()
    assert np.isnan(learn["critic_loss_detection"]).all()  # no such team here
    evaluation = json.loads((folder / "eval.json").read_text())
    assert [e["episode"] for e in evaluation["periodic"]] == [100, 200]
    assert evaluation["final"]["mean_return_by_prefix"].keys() == {"agent"}
    # TensorBoard: the curves under <results>/tb, per prefix too
    from tests.test_tensorboard_log import scalars

    got = scalars(root / "tb" / folder.relative_to(root))
    assert [s for s, _ in got["curves/agent"]] == [50, 100, 150, 200, 250, 300]
    np.testing.assert_allclose([v for _, v in got["curves/overall"]], curves["overall"],
                               rtol=1e-6)  # fmt: skip
    assert draw_all(root)[0].name == "fig_curves.png"


def test_discrete_mixed_sizes_run_resumes_bit_for_bit(tmp_path):
    """simple_speaker_listener: Discrete(3) and Discrete(5) actions (each the argmax of its
    Gumbel sample), observations of 3 and 11; stopped at episode 150, resumed."""
    from reproduce.run.config import quick

    cfg = quick(env_run.EnvRunConfig(experiment=SPEAKER, method="maddpg", seed=3))
    cfg = cfg.with_overrides({k: int(v) for k, v in (s.split("=") for s in SHORT)})
    cfg = cfg.with_overrides({"episodes": 200})
    whole = env_run.train(cfg, tmp_path / "a", progress=False)
    part = env_run.train(cfg, tmp_path / "b", progress=False, stop_after=150)
    assert (part / "resume.pt").exists() and not (part / "manifest.json").exists()
    assert env_run.train(cfg, tmp_path / "b", progress=False) == part
    for name in FILES[:-1]:
        assert (whole / name).read_bytes() == (part / name).read_bytes(), name
    assert json.loads((part / "manifest.json").read_text())["resumes"] == 1
    run = load_run(whole)
    assert run.agent_names == ["speaker_0", "listener_0"] and run.returns.shape == (200, 2)
    env = env_run.make_env(cfg)
    assert (env.kinds, env.action_dims, env.obs_dims) == (["discrete"] * 2, [3, 5], [3, 11])
    # finished: skipped; another config: refused, nothing changed
    before = (whole / "returns.npz").read_bytes()
    assert env_run.train(cfg, tmp_path / "a", progress=False) == whole
    other = ["train", "--env", SPEAKER, "--method", "maddpg", "--seed", "3", "--quick",
             "--results", str(tmp_path / "a"), *_sets(*SHORT, "episodes=200")]  # fmt: skip
    assert main([*other, "--set", "maddpg.gamma=0.9"]) == 2
    assert (whole / "returns.npz").read_bytes() == before


def test_the_issue_command_quick_mptnce_on_simple_spread(tmp_path, capsys):
    argv = ["train", "--env", SPREAD, "--method", "mptnce", "--quick", "--results", str(tmp_path)]
    assert main(argv) == 0
    folder = tmp_path / "env_runs" / "mpe2.simple_spread_v3.parallel_env" / "mptnce" / "seed0"
    assert str(folder) in capsys.readouterr().out
    assert load_run(folder).returns.shape == (48, 3)


# ------------------------------------------------------------------ refusals --------
class Toy(ParallelEnv):
    """Two agents, 3-vector observations, 5-step episodes; spaces as given."""

    metadata = {"name": "toy"}
    max_cycles = 5

    def __init__(self, action=None, observation=None, ends_at=None):
        self.possible_agents = ["a_0", "b_0"]
        self._act = action or spaces.Discrete(5)
        self._obs = observation or spaces.Box(-1, 1, (3,), np.float32)
        self.ends_at = ends_at

    def action_space(self, agent):
        return self._act

    def observation_space(self, agent):
        return self._obs

    def reset(self, seed=None, options=None):
        self.agents, self.t = list(self.possible_agents), 0
        return {a: np.zeros(3, np.float32) for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions):
        self.t += 1
        done = self.t >= (self.ends_at or self.max_cycles)
        obs = {a: np.zeros(3, np.float32) for a in self.agents}
        out = obs, {a: 1.0 for a in obs}, {a: done for a in obs}, {a: False for a in obs}
        return (*out, {a: {} for a in obs})


def box_minus_one(**kw):
    return Toy(action=spaces.Box(-1.0, 1.0, (2,), np.float32), **kw)


def multi_discrete():
    return Toy(action=spaces.MultiDiscrete([3, 3]))


def discrete_obs():
    return Toy(observation=spaces.Discrete(4))


def early_end():
    return Toy(ends_at=3)


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        ("box_minus_one", "agent 'a_0': action space Box(-1.0, 1.0, (2,), float32) is not "
                          "supported"),
        ("multi_discrete", "action space MultiDiscrete([3 3]) is not supported"),
        ("discrete_obs", "observation space Discrete(4) is not supported"),
    ],
)  # fmt: skip
def test_unsupported_space_is_refused_naming_it_before_any_file(factory, message, tmp_path,
                                                                capsys):  # fmt: skip
    argv = ["train", "--env", f"tests.test_any_env:{factory}", "--method", "maddpg",
            "--quick", "--results", str(tmp_path)]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    if "action" in message:  # and what would be taken
        assert "Box(0.0, 1.0, (n,))" in err and "Discrete(n)" in err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--env", "nosuchmodule_xyz:parallel_env"], "cannot import 'nosuchmodule_xyz'"),
        (["--env", "mpe2.simple_spread_v3"], "must look like MODULE:FACTORY"),
        (["--env", "mpe2.simple_spread_v3:nope"], "has no callable 'nope'"),
        (["--env", SPREAD, "--set", "env.nope=1"], "from --set env.KEY=VALUE"),
        (["--env", SPREAD, "--experiment", "prediction"], "one of --experiment"),
        ([], "one of --experiment"),
        (["--env", "tests.test_any_env:box_minus_one", "--set", "env.ends_at=2"], "Box(-1.0"),
    ],
)
def test_bad_env_arguments_are_explained(argv, message, tmp_path, capsys):
    full = ["train", "--method", "maddpg", "--quick", "--results", str(tmp_path), *argv]
    assert main(full) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_an_agent_that_leaves_early_is_an_error_naming_it(tmp_path, capsys):
    argv = ["train", "--env", "tests.test_any_env:early_end", "--method", "maddpg", "--quick",
            "--results", str(tmp_path)]  # fmt: skip
    assert main(argv) == 2
    assert "['a_0', 'b_0'] ended at step 3 of max_cycles=5" in capsys.readouterr().err
