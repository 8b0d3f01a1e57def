"""The reference solutions of every exercise (instructor only: not in the installed package, not in the release).

``SOLUTIONS`` maps an exercise key to its reference: a function whose name,
signature and body are what the notebook's placeholder asks for (``python -m
vs_lib assign`` splices the body into the notebook for the autograder's
copy), or the value of a choice. One module per notebook; each body uses only
``math``, ``numpy as np`` and what it imports itself, because it runs inside
the notebook's cell.
"""

from . import (nb01_camera, nb02_model, nb03_simulator, nb04_ibvs, nb05_eskf, nb06_prediction, nb07_vmpc, nb08_terrain,
               nb09_stability)

MODULES = (nb01_camera, nb02_model, nb03_simulator, nb04_ibvs, nb05_eskf, nb06_prediction, nb07_vmpc, nb08_terrain,
           nb09_stability)

SOLUTIONS = {key: ref for module in MODULES for key, ref in module.SOLUTIONS.items()}
