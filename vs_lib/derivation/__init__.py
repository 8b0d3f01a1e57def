"""Development-time derivation: the SymPy model (Eq. 5-10) in :mod:`~vs_lib.derivation.symbolic`,
the code generator :mod:`~vs_lib.derivation.codegen` that writes :mod:`vs_lib.model._generated`
(``python -m vs_lib.derivation.codegen``), and the model report (``python -m vs_lib check``).

The code generator is run as a script and is not imported here.
"""

from vs_lib.derivation import symbolic
from vs_lib.derivation.model_report import CheckResult, report

__all__ = ["symbolic", "CheckResult", "report"]
