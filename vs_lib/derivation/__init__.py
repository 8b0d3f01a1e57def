"""Development-time derivation: the SymPy model (Eq. 5-10) in :mod:`~vs_lib.derivation.symbolic`,
the code generator :mod:`~vs_lib.derivation.codegen` that writes :mod:`vs_lib.model._generated`
(``python -m vs_lib.derivation.codegen``), and the model report of
:mod:`~vs_lib.derivation.model_report` (``python -m vs_lib check``).

Nothing is imported here, so that running the code generator as a script
does not import it twice; import the modules themselves.
"""
