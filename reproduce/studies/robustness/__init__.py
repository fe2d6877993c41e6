"""MPT-NCE under the readings the paper allows, D9-D11 and Table 3, on the calibrated
scenes (``results/robustness/``)."""
