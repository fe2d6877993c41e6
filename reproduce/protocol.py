"""The protocol's numbers, each written once: what the paper fixes (D5, D21, D24) and what
this reproduction adds (seeds). Config defaults, metrics, tables and the CLI read them."""

EXPERIMENTS = ("prediction", "tracking")
"""The paper's two experiments (Sections 4.2 and 4.3)."""
BENCHMARKS = ("simple_tag", "simple_world_comm")
"""MPE's standard scenes, mpe2-exact: the benchmark nobody can argue about
(``reproduce/studies/benchmark/plan.py``)."""
SCENES = EXPERIMENTS + BENCHMARKS
"""Every scene a run may train on."""
METHODS = ("maddpg", "mptnce")
EPISODES = 25_000
"""D5: Table 3's 'maximum training times', in episodes."""
WINDOW = 1000
"""D21: curves are means over windows of this many episodes (PARL's STAT_RATE)."""
FINAL_SCENES = 1000
"""D24: scenes of each run's final prediction-rate / tracking evaluation."""
PAPER_SCENES = 100
"""D24: the paper's sample of scenes (92 of 100); evaluated as the first 100 of ours."""
SEEDS = tuple(range(10))
"""Seeds per method and experiment (the paper gives none)."""
