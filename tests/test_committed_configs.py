"""Every committed run's ``config.json`` still loads and hashes to the ``config_hash`` it
was trained under. A change to the config classes that altered a default, a type or the
resolved form would orphan the finished runs: the pipeline would no longer recognise them
and would train them again."""

import json
from pathlib import Path

from reproduce.run.config import ExperimentConfig
from reproduce.run.env_run import EnvRunConfig
from reproduce.store.runfolder import ENV_RUNS

RESULTS = Path(__file__).resolve().parents[1] / "results"
OTHER_TRAINERS = ("parl_crosscheck",)
"""Run folders written by another trainer (PARL's own MADDPG), whose settings are not an
``ExperimentConfig``: tests/test_parl_crosscheck.py checks their hashes."""


def _same(stored, now, where, out):
    if isinstance(stored, dict):
        for key, value in stored.items():
            _same(value, now.get(key), f"{where}.{key}", out)
    elif stored != now:
        out.append(f"{where}: stored {stored!r}, now {now!r}")


def test_committed_run_configs_load_resolve_to_themselves_and_keep_their_hash():
    files = sorted(
        p for p in RESULTS.rglob("config.json") if not set(p.parts) & set(OTHER_TRAINERS)
    )
    assert len(files) >= 100, "the committed protocols, calibration and studies"
    problems = []
    for path in files:
        stored = json.loads(path.read_text())
        want = stored.pop("config_hash")
        # runs on a PettingZoo env (reproduce train --env) have their own config class
        cfg = (EnvRunConfig if ENV_RUNS in path.parts else ExperimentConfig).from_dict(stored)
        if cfg.hash() != want:
            problems.append(f"{path}: hash {cfg.hash()}, stored {want}")
        _same(stored, json.loads(json.dumps(cfg.to_dict())), str(path), problems)
    assert not problems, "\n".join(problems[:10])


def test_ints_given_for_reals_hash_as_before_the_configs_were_pydantic():
    """Hashes the pre-pydantic classes (ea170d6) gave: a folder trained there with ints for
    reals (JSON ``--set env.accel=4``) resumes and is recognised here."""
    given = ExperimentConfig().with_overrides({"env": {"half_extent": 2}, "mptnce": {"delta": 0}})
    assert given.hash() == "3b75bcdb36f127e8"
    env = {"accel": 4, "collision_bonus": 0, "mutation": {"growth": 3}}
    assert ExperimentConfig(experiment="tracking", method="maddpg", env=env).hash() == (
        "6b945109a3512fc8"
    )
