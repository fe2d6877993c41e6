"""The pre-registered scene calibration (``results/calibration/``) and the calibrated
protocol it selects (``results/calibrated/``)."""
