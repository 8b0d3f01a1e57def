"""Analysis of runs and designs, never drawing: estimate and prediction errors, the stability checks of the VMPC's terminal ingredients (Eq. 25-31).
"""

from vs_lib.analysis.stability import (one_step_gain, sample_errors, NonlinearErrorModel, DecreaseResult, DecreaseReport, check_terminal_decrease, DecreaseShares, decrease_shares, nominal_closed_loop)
