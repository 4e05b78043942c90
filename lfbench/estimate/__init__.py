"""Disparity estimation from a light field's views: a registry of estimators and ``estimate_disparity``.

The paper reports every disparity-based method with ground-truth disparity
("- GT") and with disparity estimated from the input light field by its
ref. [5]; this package gives the second.  Data flow: LightField -> estimator
-> disparity -> method.  ``lfbench.estimate`` imports ``lfbench.core``,
``lfbench.ops`` and itself only.

Example::

    d = estimate_disparity(lf)  # flow, the centre view's (H, W)
    d, c = estimate_with_confidence(lf, "plane_sweep", views="all", d_range=(-2, 2))  # (S, T, H, W) each
"""

from lfbench.estimate import registry as _registry
from lfbench.estimate.api import estimate_disparity, estimate_with_confidence  # noqa: F401  (re-exported)
from lfbench.estimate.registry import *  # noqa: F403 - the registry's public names (its __all__)

__all__ = sorted([*_registry.__all__, "estimate_disparity", "estimate_with_confidence"])
