"""MADDPG against MPT-NCE on MPE's own ``simple_tag`` and ``simple_world_comm``
(``results/benchmark/``)."""
