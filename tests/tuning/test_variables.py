import numpy as np
import pytest

from cobot_design.tuning import DesignVariable, check_variables, from_unit, gain_variables, to_unit


def test_unit_round_trip_log_and_linear():
    vs = (
        DesignVariable("K11", 1e-3, 20.0, 0.0752),
        DesignVariable("G_V1", -20.0, 20.0, 1.0, scale="linear"),
        DesignVariable("r_r", 0.02, 0.04, 0.0305, scale="linear", kind="param"),
    )
    x = np.array([[0.0752, 1.0, 0.0305], [1e-3, -20.0, 0.04], [20.0, 20.0, 0.02]])
    u = to_unit(vs, x)
    assert u.shape == (3, 3)
    np.testing.assert_allclose(u[1:], [[0, 0, 1], [1, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(from_unit(vs, u), x, rtol=1e-13)
    # log scale: the geometric mean of the bounds is the middle of the unit range
    assert vs[0].to_unit(np.sqrt(1e-3 * 20.0)) == pytest.approx(0.5)
    assert vs[1].to_unit(0.0) == pytest.approx(0.5)
    assert from_unit(vs, [[0.5, 0.5, 0.5]])[0, 2] == pytest.approx(0.03)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(name="K11", lower=1.0, upper=0.5, start=0.7), "'K11'.*below upper"),
        (dict(name="K11", lower=0.1, upper=1.0, start=2.0), "'K11'.*outside"),
        (dict(name="G", lower=-1.0, upper=1.0, start=0.0), "'G'.*log scale needs lower > 0"),
        (dict(name="K", lower=0.1, upper=1.0, start=0.5, scale="cubic"), "'K'.*scale"),
        (dict(name="K", lower=0.1, upper=1.0, start=0.5, kind="gear"), "'K'.*kind"),
        (
            dict(name="r_q", lower=0.1, upper=1.0, start=0.5, kind="param"),
            "'r_q'.*robot parameter",
        ),
        (dict(name="K", lower=0.1, upper=np.inf, start=0.5), "'K'.*upper"),
    ],
)
def test_bad_variables_name_themselves(kw, match):
    with pytest.raises(ValueError, match=match):
        DesignVariable(**kw)


def test_check_variables_against_the_controller():
    names = ("K11", "K12", "K21", "K22")
    vs = gain_variables(names, [0.07, 0.08, 0.005, 0.005], [(1e-3, 20)] * 2 + [(1e-4, 2)] * 2)
    check_variables(vs, names)
    assert all(v.scale == "log" for v in vs)
    with pytest.raises(ValueError, match="'K33'.*not a gain"):
        check_variables((DesignVariable("K33", 0.1, 1.0, 0.5),), names)
    with pytest.raises(ValueError, match="'K11' is given twice"):
        check_variables((vs[0], vs[0]), names)
    with pytest.raises(ValueError, match="3 entries"):
        to_unit(vs[:3], [1.0, 2.0])
    d = vs[0].to_dict()
    assert DesignVariable.from_dict(d) == vs[0]
    with pytest.raises(ValueError, match="'bound'"):
        DesignVariable.from_dict({**d, "bound": 1})
