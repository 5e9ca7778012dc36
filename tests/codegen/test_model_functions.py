"""Model Functions: parameter binding, names and shapes."""

import casadi as ca
import numpy as np
import pytest

from cobot_design import numeric_model
from cobot_design.codegen.model_functions import bind_parameters, model_functions_for


def test_bind_parameters_keeps_names_and_kind():
    fns = model_functions_for(2)
    p = numeric_model().p
    for name, f in fns.functions.items():
        g = bind_parameters(f, p)
        assert g.name() == name
        assert g.name_in() == f.name_in()[:-1] and g.name_out() == f.name_out()
        assert g.is_a("SXFunction")
        args = [np.full(f.size_in(i), 0.3) for i in range(f.n_in() - 1)]
        for a, b in zip(g.call(args), f.call([*args, p]), strict=True):
            np.testing.assert_array_equal(np.array(a), np.array(b))


def test_bind_parameters_of_an_mx_function():
    x, p = ca.MX.sym("x", 2), ca.MX.sym("p", 2)
    f = ca.Function("f", [x, p], [x * p], ["x", "p"], ["y"])
    g = bind_parameters(f, [2.0, 3.0])
    assert g.is_a("MXFunction") and g.name_in() == ["x"]
    np.testing.assert_array_equal(np.array(g([1.0, 1.0])).ravel(), [2.0, 3.0])


def test_bind_parameters_errors():
    fns = model_functions_for(2)
    with pytest.raises(ValueError, match="p must have 12 entries for 'mass_matrix', got 3"):
        bind_parameters(fns["mass_matrix"], [1.0, 2.0, 3.0])
    x = ca.SX.sym("x")
    with pytest.raises(ValueError, match="function 'f' has no parameter input 'p'"):
        bind_parameters(ca.Function("f", [x], [x]), [1.0])


@pytest.mark.parametrize("n_links", [2, 3])
def test_link_angle_trigonometry_by_angle_addition(n_links):
    # one sine and one cosine per joint angle in every Function, the sums q1 + q2 + ...
    # by angle addition (the values are checked against SymPy in tests/model and
    # tests/codegen/test_c_export.py)
    for name, f in model_functions_for(n_links).functions.items():
        ops = [f.instruction_id(i) for i in range(f.n_instructions())]
        assert ops.count(ca.OP_SIN) <= n_links and ops.count(ca.OP_COS) <= n_links, name
