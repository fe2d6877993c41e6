"""Committed runs retrained elsewhere (``results/reruns/``): ``verify-run`` (a run's first
episodes, byte for byte) and ``compare-rerun`` (a rerun folder against the committed seeds)."""
