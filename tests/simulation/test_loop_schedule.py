"""The step's instructions critical path first: the same values, in a valid order."""

import casadi as ca
import numpy as np
import pytest

from cobot_design.simulation import Sensors, _compile, prepare
from cobot_design.simulation._compile import compile_loop, new_accumulator
from cobot_design.simulation._loop_schedule import (
    LATENCY,
    critical_path_first,
    strip_order_output,
)
from cobot_design.simulation._run_inputs import run_inputs
from tests.codegen._clib import needs_cc


def _toy() -> ca.Function:
    z, c, s = ca.SX.sym("z", 3), ca.SX.sym("c", 2), ca.SX.sym("s", 1)
    slow = ca.sqrt(ca.sin(z[0]) ** 2 + c[0]) / (z[1] + 2.0)  # a long chain
    fast = z[2] * c[1] + s[0]  # off it
    return ca.Function("toy", [z, c, s], [ca.vertcat(slow + fast, z[2]), ca.vertcat(fast, 3.0)])


def test_the_order_lists_each_value_once_highest_first_and_keeps_the_outputs():
    f = _toy()
    g = critical_path_first(f)
    assert g is not None and g.name() == f.name() and g.n_out() == f.n_out() + 1
    computed = [
        k
        for k in range(f.n_instructions())
        if f.instruction_id(k) not in (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST)
    ]
    assert g.nnz_out(0) == len(computed)
    # the first value computed is the start of the longest chain (sin), not the cheap one
    first = g.instructions_sx()[
        next(
            k
            for k in range(g.n_instructions())
            if g.instruction_id(k) not in (ca.OP_INPUT, ca.OP_CONST)
        )
    ]
    assert first.is_op(ca.OP_SIN) and LATENCY[ca.OP_SIN] > LATENCY[ca.OP_DIV]
    rng = np.random.default_rng(1)
    for _ in range(20):
        point = [rng.normal(size=f.nnz_in(i)) for i in range(f.n_in())]
        for a, b in zip(f.call(point), g.call(point)[1:], strict=True):
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_the_order_output_is_stripped_from_the_c_or_the_order_is_refused():
    g = critical_path_first(_toy())
    gen = ca.CodeGenerator("toy.c", {"with_header": False})
    gen.add(g)
    src = gen.dump()
    text = strip_order_output(src, g)
    assert text is not None and "res[0]" not in text and "res[1][0]" in text
    assert strip_order_output(src.replace("res[0]!=0", "res[0] != 0", 1), g) is None


def test_a_function_that_is_not_plain_sx_keeps_casadis_order():
    x = ca.MX.sym("x", 2)
    assert critical_path_first(ca.Function("m", [x], [ca.sin(x)])) is None


def _run(loop, z0, c, seq, n, every, targets=None):
    y = np.empty((-(-n // every), loop.ny))
    acc = new_accumulator()
    z_f, done = loop.run(z0, c, seq, y, n, np.inf, every=every, targets=targets, acc=acc)
    return y, acc, z_f, done


CASES = [  # controller, path, sensing, reference
    ("velocity-ratio", "circle", "ideal", "time"),
    ("hold-ratio", "circle", "encoder", "path"),
    ("velocity-ratio", "generated:arc:3", "encoder", "time"),
    ("hold-ratio", "generated:arc:3", "ideal", "path"),
]


@needs_cc
@pytest.mark.parametrize("controller, path, sensing, reference", CASES)
def test_the_compiled_loop_in_either_order_gives_the_same_bits(
    monkeypatch, controller, path, sensing, reference
):
    settings = "ideal" if sensing == "ideal" else None
    sensors = None if sensing == "ideal" else Sensors.encoder(4096, 30)
    prep = prepare(
        path, controller, t_f=2.0, settings=settings, sensors=sensors, reference=reference
    )
    sim = prep.sim
    # the ordered C is used (a spline's cells and a joint path's table are calls)
    assert "res[0] = 0; res[1] = zn;" in _compile._source(sim.step, sim.y.slices)
    monkeypatch.setattr(_compile, "_CRITICAL_PATH_FIRST", False)
    plain = compile_loop(sim.step, sim.y.slices)
    monkeypatch.setattr(_compile, "_CRITICAL_PATH_FIRST", True)
    ordered = compile_loop(sim.step, sim.y.slices)
    assert plain.library != ordered.library
    z0, c, seq, *_ = run_inputs(prep, None, "leader", None, None)
    from cobot_design.simulation._run_logs import end_targets

    targets = end_targets(prep)
    for every in (1, 7):
        a = _run(plain, z0, c, seq, prep.n_samples, every, targets)
        b = _run(ordered, z0, c, seq, prep.n_samples, every, targets)
        assert a[3] == b[3] == prep.n_samples
        for u, v in zip(a[:3], b[:3], strict=True):
            assert u.tobytes() == v.tobytes()
