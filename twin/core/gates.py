"""The statistical gates of the package, one definition each.

:data:`CHI2_GATE_2DOF` gates every 2-dof residual (range and bearing of one reflector, or its
x and y): the tracking association, the outlier test after refinement, the EKF's NIS gate and
the map monitor's "moved" test all read it.
"""

from __future__ import annotations

from scipy.stats import chi2

#: confidence of the 2-dof gate: a correct observation exceeds it once in a thousand
GATE_CONFIDENCE = 0.999
#: chi2(2 dof) at :data:`GATE_CONFIDENCE` is 13.8155; rounded to 0.1 (13.8), the value every
#: gate of the package has used since the start (the golden and determinism tests pin it)
CHI2_GATE_2DOF: float = round(float(chi2.ppf(GATE_CONFIDENCE, 2)), 1)
