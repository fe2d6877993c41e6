"""The run store: the run-folder format, atomic files, folder locks and a run's identity.
Torch-free; imports nothing of ``reproduce.run``, ``reproduce.analysis`` or the studies."""
