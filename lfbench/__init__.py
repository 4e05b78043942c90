"""lfbench: a benchmark and evaluation harness for sparse light-field refocusing.

Data flow: scene -> render -> LightField -> method -> score -> report.
Importing lfbench imports neither Mitsuba nor any method plugin; both load
on first use (see :mod:`lfbench.render.mitsuba` and :mod:`lfbench.refocusing.registry`).
"""

from lfbench.ops.aperture import Aperture
from lfbench.core.geometry import GridGeometry
from lfbench.core.lightfield import LightField, Reference, load
from lfbench.refocusing.request import (
    FocusOutsideRangeWarning,
    Request,
    Result,
    note_range_source,
    refocus,
    refocus_timed,
)
from lfbench.refocusing.registry import METHODS, Needs, register_method
from lfbench.core.regions import regions

__version__ = "0.1.0"


def estimate_disparity(lf, estimator=None, *, views="centre", **params):
    """The disparity of `lf` estimated from its views (:func:`lfbench.estimate.estimate_disparity`).

    Imported on first use, so that ``import lfbench`` stays free of OpenCV.
    """
    from lfbench.estimate import estimate_disparity as estimate

    return estimate(lf, estimator, views=views, **params)

__all__ = [
    "Aperture",
    "FocusOutsideRangeWarning",
    "GridGeometry",
    "LightField",
    "METHODS",
    "Needs",
    "Reference",
    "Request",
    "Result",
    "estimate_disparity",
    "load",
    "note_range_source",
    "refocus",
    "refocus_timed",
    "regions",
    "register_method",
    "__version__",
]
