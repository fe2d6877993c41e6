"""PARL 2.2.1's own MADDPG against our port on ``simple_tag`` (``results/parl_crosscheck/``):
the launcher, the control and the report (main venv). The Paddle side keeps its module path,
``reproduce/parl_crosscheck/``, which the committed runs' manifests record."""
