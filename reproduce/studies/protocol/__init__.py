"""The paper's protocol (2 experiments x 2 methods x 10 seeds, ``results/runs/``): its
plan, and the commands that train, evaluate, report and render it, with the tools over any
results folder (``check``, ``config``, ``demo``). Its report is ``reproduce.analysis.report``."""
