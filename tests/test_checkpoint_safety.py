"""Checkpoints hold data only: a run's ``resume.pt`` loads with ``weights_only=True``, a
checkpoint whose unpickling would run code is refused with its path and the reason before
anything of it runs, and a run resumed from a data-only checkpoint is byte-identical to
one trained in one sitting."""

from __future__ import annotations

import hashlib
import os

import numpy as np
import pytest
import torch

from reproduce.cli import main
from reproduce.run.checkpoint import load_checkpoint
from reproduce.run.config import ExperimentConfig, quick
from reproduce.run.train import train
from reproduce.store.runfolder import run_folder

FILES = ("returns.npz", "learn.npz", "eval.json", "policy_final.pt", "policy_mid.pt")


def _cfg() -> ExperimentConfig:
    return quick(ExperimentConfig(experiment="tracking", method="mptnce", seed=0))


def _digest(folder) -> dict:
    return {f: hashlib.sha256((folder / f).read_bytes()).hexdigest() for f in FILES}


class _RunsCode:
    """Unpickling this runs a shell command (what a hostile resume.pt would carry)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_data_only_checkpoint_resumes_byte_identically(tmp_path):
    whole = train(_cfg(), tmp_path / "whole", progress=False)
    part = train(_cfg(), tmp_path / "part", progress=False, stop_after=16)
    ck = torch.load(part / "resume.pt", weights_only=True)  # data only: no error
    assert ck["episode"] == 16 and ck["returns"].dtype == torch.float64
    assert load_checkpoint(part / "resume.pt")["episode"] == 16
    train(_cfg(), tmp_path / "part", progress=False)
    assert _digest(part) == _digest(whole)


def test_a_checkpoint_that_would_run_code_is_refused_and_never_run(tmp_path, capsys):
    marker = tmp_path / "code-ran"
    folder = train(_cfg(), tmp_path / "r", progress=False, stop_after=16)
    ck = torch.load(folder / "resume.pt", weights_only=True)
    ck["evals"] = [_RunsCode(marker)]
    torch.save(ck, folder / "resume.pt")
    with pytest.raises(ValueError, match="not a data-only checkpoint") as err:
        train(_cfg(), tmp_path / "r", progress=False)
    assert str(folder / "resume.pt") in str(err.value) and "system" in str(err.value)
    assert not marker.exists()
    args = ["train", "--experiment", "tracking", "--method", "mptnce", "--quick",
            "--results", str(tmp_path / "r"), "--no-tensorboard"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "resume.pt: not a data-only checkpoint" in err
    assert "GLOBAL posix.system" in err or "GLOBAL nt.system" in err
    assert not marker.exists()


def test_a_checkpoint_of_the_older_format_is_refused_by_path(tmp_path):
    folder = train(_cfg(), tmp_path / "r", progress=False, stop_after=16)
    ck = torch.load(folder / "resume.pt", weights_only=True)
    ck["returns"] = ck["returns"].numpy()  # as resume.pt held it before: an ndarray
    torch.save(ck, folder / "resume.pt")
    with pytest.raises(ValueError, match="Delete it to restart the run") as err:
        load_checkpoint(folder / "resume.pt")
    assert str(folder / "resume.pt") in str(err.value)
    assert run_folder(tmp_path / "r", _cfg()) == folder
    np.testing.assert_array_equal(
        torch.load(folder / "resume.pt", weights_only=False)["returns"], ck["returns"]
    )  # the file itself is intact: refused, not damaged


def test_the_data_file_round_trips_every_rng_state_and_refuses_what_is_not_data(tmp_path):
    import pickle
    import random

    from reproduce.store import datafile

    rng = random.Random(3)
    np.random.seed(5)  # noqa: NPY002 -- the legacy global RNG is what PARL's driver saves
    state = {"random": rng.getstate(), "numpy": np.random.get_state(),  # noqa: NPY002
             "pcg": np.random.default_rng(1).bit_generator.state, "count": np.int64(7),
             "rows": np.arange(6, dtype=np.float32).reshape(2, 3), "nan": float("nan"),
             "keys": {3: "an int key"}, "big": 2**100, "list": [1, 2.5, None, "a"]}  # fmt: skip
    back = datafile.loads(datafile.dumps(state))
    assert back["random"] == rng.getstate() and back["pcg"] == state["pcg"]
    assert back["numpy"][0] == "MT19937"
    np.testing.assert_array_equal(back["numpy"][1], state["numpy"][1])
    assert type(back["count"]) is np.int64 and back["rows"].dtype == np.float32
    assert (
        back["keys"] == {3: "an int key"} and back["big"] == 2**100 and back["nan"] != back["nan"]
    )
    marker = tmp_path / "code-ran"
    hostile = pickle.dumps(_RunsCode(marker))
    with pytest.raises(ValueError, match="resume.npz: not a data-only checkpoint"):
        datafile.loads(hostile, "resume.npz")
    with pytest.raises(ValueError, match="not a data-only checkpoint"):
        datafile.loads(datafile.dumps(state)[:200], "resume.npz")  # truncated
    with pytest.raises(TypeError, match=r"checkpoint\.x: _RunsCode is not data"):
        datafile.dumps({"x": _RunsCode(marker)})
    with pytest.raises(TypeError, match="an array of Python objects"):
        datafile.dumps({"x": np.array([object()], dtype=object)})
    assert not marker.exists()
