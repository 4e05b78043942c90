"""The ablation variants of the improved filter: ``spatio_angular`` with one of its additions over the printed
filter switched off, each a registered method of its own.

Each variant is ``spatio_angular`` (single scale, lfbench's Algorithm 1) with
one parameter's default set back to what the printed filter does, so that a
suite can run them side by side on the same scenes and ``lfbench ablation``
can pair each with the full filter:

===========================  ======================================  =======================================
variant                      switched off (parameter = value)        what the printed filter does instead
===========================  ======================================  =======================================
``spatio_angular.binary_alpha``   ``foreground_alpha = "binary"``    alpha_f = I_f^d > 0 (Eq. 12)
``spatio_angular.one_denominator``  ``denominator = "one"``          Eq. 12's "+ 1" as printed
``spatio_angular.centre_masks``   ``masks = "centre"``               the centre's alpha_d moved to every view
``spatio_angular.nearest_read``   ``interpolation = "nearest"``      whole-pixel reads of each copy (Eq. 9)
===========================  ======================================  =======================================

The components the printed filter has over shift-and-sum are measured by
methods that exist already: the pyramid (``spatio_angular_paper_ms`` against
``spatio_angular_paper``), the spatio-angular kernels of Eq. 10
(``spatio_angular_paper_ms`` against ``spatio_angular_pyramid``), and
everything at once (against ``sas``); the multi-scale pyramid of the improved
filter is ``spatio_angular_ms`` against ``spatio_angular``.  The report
(:mod:`lfbench.report.ablation`) pairs every registered ``<method>.<what>``
with ``<method>``, and those fixed pairs as its own table.
"""

from __future__ import annotations

import dataclasses

from lfbench import register_method

from .lfrefocus import lf_refocus
from .params import SpatioAngularParams

#: variant name -> (the one field set back, its value, what that switches off)
ABLATIONS = {
    "spatio_angular.binary_alpha": ("foreground_alpha", "binary", "soft foreground coverage (Eq. 12 alpha_f)"),
    "spatio_angular.one_denominator": ("denominator", "one", "Eq. 12 denominator read + alpha_F"),
    "spatio_angular.centre_masks": ("masks", "centre", "each view's own warped masks (Eq. 11 alpha_d)"),
    "spatio_angular.nearest_read": ("interpolation", "nearest", "sub-pixel reads of the copies (Eq. 9-10)"),
}

def _params_without(field: str, value) -> type:
    """``SpatioAngularParams`` with ``field``'s default set to ``value`` (every other field and check as is)."""
    name = "SpatioAngularParams_" + field
    return dataclasses.make_dataclass(name, [(field, type(value), dataclasses.field(default=value))],
                                      bases=(SpatioAngularParams,), frozen=True)


def _variant(name: str):
    def method(lf, request, params):
        return lf_refocus(lf, request, params, multiscale=False)

    method.__name__ = method.__qualname__ = name.replace(".", "_")
    return method


for _name, (_field, _value, _what) in ABLATIONS.items():
    register_method(_name, params=_params_without(_field, _value), needs="centre",
                    summary=f"ablation: spatio_angular without {_what} ({_field} = {_value!r})")(_variant(_name))
