"""The opt-in fast kernels (``agents/kernels.py``): the thin last layer and its gradients
equal ``baddbmm``'s to float32 rounding, ``exact`` mode is ``baddbmm`` itself, a bad mode
is refused naming the variable, and a run with ``--kernels fast`` keeps its config hash
(so ``compare-rerun`` pairs it with its exact twin) and records the mode."""

from __future__ import annotations

import json

import pytest
import torch

from agents import kernels
from reproduce.cli import main
from reproduce.run.config import ExperimentConfig, quick
from reproduce.store.runfolder import run_folder


def _inputs(n: int):
    g = torch.Generator().manual_seed(n)
    h = torch.randn(4, 256, 64, generator=g, requires_grad=True)
    w = torch.randn(4, 64, n, generator=g, requires_grad=True)
    b = torch.randn(4, 1, n, generator=g, requires_grad=True)
    return b, h, w


@pytest.mark.parametrize("n", [1, 5])
def test_the_thin_head_and_its_gradients_equal_baddbmm_to_rounding(monkeypatch, n):
    b, h, w = _inputs(n)
    ref = torch.baddbmm(b, h, w)
    grads_ref = torch.autograd.grad(ref.square().sum(), (b, h, w))
    monkeypatch.setenv(kernels.ENV, "fast")
    out = kernels.head(b, h, w)
    grads = torch.autograd.grad(out.square().sum(), (b, h, w))
    torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-4)
    for got, want in zip(grads, grads_ref, strict=True):
        assert got.shape == want.shape
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-3)
    with torch.no_grad():
        torch.testing.assert_close(kernels.head(b, h, w), ref, rtol=1e-5, atol=1e-4)


def test_exact_mode_is_baddbmm_bit_for_bit(monkeypatch):
    b, h, w = _inputs(5)
    monkeypatch.delenv(kernels.ENV, raising=False)
    assert torch.equal(kernels.head(b, h, w), torch.baddbmm(b, h, w))
    monkeypatch.setenv(kernels.ENV, "exact")
    assert torch.equal(kernels.head(b, h, w), torch.baddbmm(b, h, w))


def test_a_bad_kernel_mode_is_refused_naming_the_variable(monkeypatch):
    monkeypatch.setenv(kernels.ENV, "turbo")
    with pytest.raises(ValueError, match=r"REPRODUCE_KERNELS must be one of \('exact', 'fast'\)"):
        kernels.mode()


def test_a_fast_run_keeps_its_config_hash_and_records_the_mode(tmp_path, monkeypatch):
    monkeypatch.setenv(kernels.ENV, "exact")  # undone at teardown, main's setting too
    args = ["train", "--experiment", "prediction", "--method", "mptnce", "--quick"]
    assert main([*args, "--kernels", "fast", "--results", str(tmp_path / "f")]) == 0
    monkeypatch.setenv(kernels.ENV, "exact")  # main set it for this process
    assert main([*args, "--results", str(tmp_path / "e")]) == 0
    cfg = quick(ExperimentConfig(experiment="prediction", method="mptnce"))
    fast, exact = (run_folder(tmp_path / k, cfg) for k in ("f", "e"))
    mf, me = (json.loads((f / "manifest.json").read_text()) for f in (fast, exact))
    assert mf["config_hash"] == me["config_hash"] == cfg.hash()
    assert mf["kernels"] == ["fast"] and me["kernels"] == ["exact"]
    # the learner ran the fast products: its learn statistics are not the exact run's bits
    assert (fast / "learn.npz").read_bytes() != (exact / "learn.npz").read_bytes()


def test_verify_run_retrains_a_fast_run_with_fast_kernels(tmp_path, monkeypatch):
    from reproduce.studies.reruns.verify_run import verify

    monkeypatch.setenv(kernels.ENV, "exact")
    args = ["train", "--experiment", "tracking", "--method", "maddpg", "--quick"]
    assert main([*args, "--kernels", "fast", "--results", str(tmp_path)]) == 0
    monkeypatch.setenv(kernels.ENV, "exact")
    folder = run_folder(tmp_path, quick(ExperimentConfig(experiment="tracking", method="maddpg")))
    assert verify(folder, episodes=40)["identical"]
    assert kernels.mode() == "exact"  # the process's own mode is back
    # the same run said to be exact is not retrained to its bytes (the mode matters)
    manifest = folder / "manifest.json"
    manifest.write_text(
        manifest.read_text().replace('"kernels": [\n    "fast"', '"kernels": [\n    "exact"')
    )
    assert json.loads(manifest.read_text())["kernels"] == ["exact"]
    assert not verify(folder, episodes=40)["identical"]
