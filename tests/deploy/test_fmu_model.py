"""The variables of an FMU are checked when made."""

from __future__ import annotations

import pytest

from cobot_design.deploy.fmu_model import FmuVariable


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(causality="local", variability="discrete"), "causality of 'u'"),
        (dict(causality="parameter", variability="discrete"), "fixed or tunable"),
        (dict(causality="input", variability="tunable"), "discrete or continuous"),
        (dict(causality="input", variability="discrete", unit="deg"), "unit of 'u'"),
        (dict(causality="input", variability="discrete", start=float("nan")), "start of 'u'"),
    ],
)
def test_bad_variables_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FmuVariable("u", description="x", **kwargs)


def test_a_good_variable():
    v = FmuVariable("K11", "parameter", "tunable", "gain", None, 2.5)
    assert (v.causality, v.variability, v.start) == ("parameter", "tunable", 2.5)
