"""Running experiments: configs, the loop, training, evaluation, resume and launchers; the
runs are written through ``reproduce/store`` and read by ``reproduce/analysis``."""
