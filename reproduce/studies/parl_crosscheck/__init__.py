"""PARL 2.2.1's own MADDPG against our port on ``simple_tag`` (``results/parl_crosscheck/``):
the launcher, the control (ours in PARL's update order) and the report, in the main venv.
The Paddle side (the driver and what it imports inside ``.parl-venv``) keeps its module
path, ``reproduce/parl_crosscheck/``, which the committed runs' manifests record."""
