"""PARL 2.2.1's own MADDPG (PaddlePaddle 2.6.2) on our ``paper_env`` (issue 23): the driver and
what it imports run inside ``.parl-venv`` (``make parl-venv``) and import no torch; ``settings``
is shared with the launcher (``reproduce/studies/parl_crosscheck/``) in the main venv."""
