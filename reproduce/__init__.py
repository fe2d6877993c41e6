"""The experiment pipeline: where paper_env (the world) and agents (learning) meet."""
