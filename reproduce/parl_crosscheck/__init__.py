"""PARL 2.2.1's own MADDPG (PaddlePaddle 2.6.2) on our ``paper_env``, for the end-to-end
crosscheck against our torch port (issue 23).

``driver`` (with ``model``, ``agent``, ``checkpoint``, ``runfolder``) runs inside
``.parl-venv`` (``make parl-venv``) and imports no torch; ``launcher`` runs in the main
venv and starts the driver there as subprocesses. ``settings`` is shared by both. Nothing
here is imported by ``reproduce/__init__.py``.
"""
