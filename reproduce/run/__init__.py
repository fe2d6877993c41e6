"""Running experiments: configs, training, the run store, evaluation, launchers, and the
plans of the calibration and the studies (``reproduce/analysis`` reads what they write)."""
