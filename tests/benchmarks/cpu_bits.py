"""Where the last bits of a run part between CPU kernels: each stage of training on fixed
inputs, under several instruction-set settings, compared bit for bit with this machine's
own kernels (or another setting's, ``--against``).

    .venv/bin/python -m tests.benchmarks.cpu_bits [--settings native,aten-avx2,...]
    .venv/bin/python -m tests.benchmarks.cpu_bits --against mkl-cbwr-avx2 \
        --settings mkl-cbwr-avx2,avx2-machine+cbwr-avx2

A setting is a set of environment variables that makes the libraries pick other kernels,
as another CPU type would: ``ATEN_CPU_CAPABILITY`` for torch's elementwise kernels,
``MKL_ENABLE_INSTRUCTIONS`` / ``MKL_CBWR`` for MKL's matrix products, and
``NPY_DISABLE_CPU_FEATURES`` for numpy's. Each setting runs in its own process (the
libraries read them at import). The stages, in the order a training step uses them:

- ``env``: 500 steps of the prediction scene under a fixed action sequence (numpy
  float32 physics, reset draws included);
- ``init``: the learner's initial weights from its seed (torch's RNG and init kernels);
- ``uniform``: the acting generator's Gumbel uniforms;
- ``gumbel``: ``softmax(logits - log(-log u))`` on fixed logits and uniforms;
- ``softmax``: the evaluation policy's softmax on fixed logits;
- ``act``: the actors' batched forward pass on fixed observations (``baddbmm``);
- ``learn``: one learn round from a replay memory of fixed transitions.

This prints a table and never asserts (REPRODUCIBILITY.md, "Rerunning on your own
machine", quotes it).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys

SETTINGS = {
    "native": {},
    "aten-avx2": {"ATEN_CPU_CAPABILITY": "avx2"},
    "aten-default": {"ATEN_CPU_CAPABILITY": "default"},
    "mkl-avx2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "mkl-cbwr-compatible": {"MKL_CBWR": "COMPATIBLE"},
    "mkl-cbwr-avx2": {"MKL_CBWR": "AVX2"},
    "numpy-no-avx512": {
        "NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL "
        "AVX512_ICL AVX512_SPR"
    },
    "avx2-machine": {
        "ATEN_CPU_CAPABILITY": "avx2",
        "MKL_ENABLE_INSTRUCTIONS": "AVX2",
        "NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL "
        "AVX512_ICL AVX512_SPR",
    },
    "avx2-machine+cbwr-avx2": {
        "ATEN_CPU_CAPABILITY": "avx2",
        "MKL_ENABLE_INSTRUCTIONS": "AVX2",
        "MKL_CBWR": "AVX2",
        "NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL "
        "AVX512_ICL AVX512_SPR",
    },
}
STAGES = ("env", "init", "uniform", "gumbel", "softmax", "act", "learn")


def emit() -> dict:
    """Every stage's output on this process's kernels, as arrays."""
    import numpy as np
    import torch

    from agents import MADDPGConfig, MultiAgent
    from agents.batch import gumbel_softmax, softmax
    from paper_env import VectorEnv

    torch.set_num_threads(1)
    out: dict[str, np.ndarray] = {}
    env = VectorEnv("prediction", n_worlds=1)
    obs = env.reset(seed=0)
    acts = np.random.default_rng(1).random((500, 1, env.n_agents, 5), dtype=np.float32)
    seen = []
    for t in range(500):
        if t and t % 25 == 0:
            obs = env.reset()
        obs, rew, *_ = env.step(acts[t])
        seen.append(np.concatenate([o.ravel() for o in obs] + [np.ravel(rew)]))
    out["env"] = np.stack(seen)
    cfg = MADDPGConfig(batch_size=256, learn_start=1000, buffer_size=5000)
    agent = MultiAgent(env.obs_dims, 5, cfg, seed=0)
    out["init"] = _weights(agent)
    u = torch.empty(10000).uniform_(1e-4, 1 - 1e-4, generator=agent.act_generator)
    out["uniform"] = u.numpy()
    rng = np.random.default_rng(2)
    logits = torch.from_numpy(rng.normal(0, 3, (8, 256, 5)).astype(np.float32))
    uu = torch.from_numpy(rng.uniform(1e-4, 1 - 1e-4, (8, 256, 5)).astype(np.float32))
    out["gumbel"] = gumbel_softmax(logits, uu).numpy()
    out["softmax"] = softmax(logits).numpy()
    fixed_obs = [rng.normal(0, 1, (64, d)).astype(np.float32) for d in env.obs_dims]
    out["act"] = agent._actors.logits(fixed_obs, 64).detach().numpy()
    n = env.n_agents
    for _ in range(1100):
        o = [rng.normal(0, 1, (1, d)).astype(np.float32) for d in env.obs_dims]
        o2 = [rng.normal(0, 1, (1, d)).astype(np.float32) for d in env.obs_dims]
        a = rng.dirichlet(np.ones(5), (1, n)).astype(np.float32)
        r = rng.normal(0, 1, (1, n)).astype(np.float32)
        agent.store(o, a, r, o2, np.zeros((1, n), bool))
    agent.learn()
    out["learn"] = _weights(agent)
    return out


def _weights(agent):
    import numpy as np

    return np.concatenate([p.detach().ravel().numpy() for p in agent.algorithm.model.parameters()])


def _run(setting: str) -> dict:
    env = {**os.environ, **SETTINGS[setting], "OMP_NUM_THREADS": "1"}
    code = "from tests.benchmarks.cpu_bits import _dump; _dump()"
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, check=True)
    import numpy as np

    with np.load(io.BytesIO(res.stdout)) as z:
        return {k: z[k] for k in z.files}


def _dump() -> None:
    import numpy as np
    import torch

    arrays = emit()
    arrays["capability"] = np.array(torch.backends.cpu.get_cpu_capability())
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    sys.stdout.buffer.write(buf.getvalue())


def compare(settings: list[str], against: str = "native") -> list[dict]:
    import numpy as np

    ref = _run(against)
    rows = []
    for name in settings:
        got = ref if name == against else _run(name)
        row = {"setting": name, "torch capability": str(got["capability"])}
        for stage in STAGES:
            a, b = ref[stage], got[stage]
            if a.tobytes() == b.tobytes():
                row[stage] = "identical"
            else:
                diff = np.abs(a.astype(np.float64) - b.astype(np.float64))
                row[stage] = f"{int((a != b).sum())}/{a.size} differ, max {diff.max():.1e}"
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--settings", default=",".join(SETTINGS), help="comma-separated")
    parser.add_argument("--against", default="native", help="the reference setting")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)
    names = [s for s in args.settings.split(",") if s]
    bad = [s for s in [*names, args.against] if s not in SETTINGS]
    if bad:
        raise SystemExit(f"--settings must be among {list(SETTINGS)}, got {bad}")
    rows = compare(names, args.against)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    cols = ["setting", "torch capability", *STAGES]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(str(r[c]) for c in cols) + " |")
    print(f"\nEvery stage against the setting {args.against!r}; settings:")
    for name in names:
        print(f"- {name}: {SETTINGS[name] or 'none'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
