"""Table 5's stability rule: readings D30-D32 fitted on our MADDPG against the paper's
(``results/stability/``)."""
