"""Runs of ``train --env``: any PettingZoo ParallelEnv (``results/env_runs/``). Their
training is ``reproduce.run.env_run``; here are their curves."""
