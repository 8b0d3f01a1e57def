"""Analysis of runs and designs, never drawing: estimate errors and the stability checks of the VMPC.

The stability checks test the terminal ingredients of the paper's Eq. 25-31 on samples and along runs.
"""

from __future__ import annotations

from vs_lib.analysis.errors import EstimateRMSE, estimate_error, estimate_rmse
from vs_lib.analysis.stability import (check_terminal_decrease, decrease_shares, nominal_closed_loop,
    one_step_gain, sample_errors, NonlinearErrorModel, DecreaseResult, DecreaseReport, DecreaseShares)

__all__ = ["EstimateRMSE", "estimate_error", "estimate_rmse", "check_terminal_decrease", "decrease_shares",
    "nominal_closed_loop", "one_step_gain", "sample_errors", "NonlinearErrorModel", "DecreaseResult",
    "DecreaseReport", "DecreaseShares"]
