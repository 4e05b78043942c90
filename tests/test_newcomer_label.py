"""`register_method(..., label=...)`: an optional display name kept on the method's spec, checked when registered."""

from __future__ import annotations

import numpy as np
import pytest

from lfbench import register_method
from lfbench.refocusing.registry import METHODS


def test_label_is_kept_on_the_spec():
    try:
        @register_method("t_labelled", label="My method", summary="a test method")
        def labelled(lf, request, params):
            return np.zeros((2, 2, 3), np.float32)

        assert METHODS.get("t_labelled").label == "My method"
        assert METHODS.get("t_labelled").name == "t_labelled"
    finally:
        METHODS.unregister("t_labelled")


def test_no_label_is_none():
    try:
        @register_method("t_unlabelled")
        def unlabelled(lf, request, params):
            return np.zeros((2, 2, 3), np.float32)

        assert METHODS.get("t_unlabelled").label is None
    finally:
        METHODS.unregister("t_unlabelled")


@pytest.mark.parametrize("bad", ["", "   ", 3, ["My method"]])
def test_a_bad_label_is_refused_when_registered(bad):
    with pytest.raises(ValueError, match="label of method 't_bad_label' must be a non-empty string"):
        register_method("t_bad_label", label=bad)
    assert "t_bad_label" not in METHODS
