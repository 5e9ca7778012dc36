import os
import subprocess
import sys

import numpy as np
import pytest

from cobot_design.params import CobotParams, example_chain
from cobot_design.paths.generate import (
    DEFAULT_MARGIN,
    FAMILIES,
    generate_path,
    generated_curve,
    generated_path,
    make_spec,
    parse_spec,
)
from cobot_design.paths.ik_chain import chain_joint_path, chain_workspace, check_chain_workspace
from cobot_design.paths.reference import check_workspace, joint_path, radius_extremes

ROBOTS = {"2-link": CobotParams(), "3-link": example_chain(3)}


@pytest.mark.parametrize("robot", list(ROBOTS), ids=list(ROBOTS))
@pytest.mark.parametrize("family", FAMILIES)
def test_every_path_keeps_the_margin_on_the_simulated_spline(family, robot):
    params = ROBOTS[robot]
    r_in, r_out = chain_workspace(params)
    m = DEFAULT_MARGIN
    for seed in range(12):
        gp = generate_path(family, seed, params)
        curve = gp.curve()
        assert curve.closed == (family == "loop") and curve.table is not None
        # the Curve's own exact radius extremes (independent of the generator's check)
        _, X = radius_extremes(curve, (r_in + m) ** 2, (r_out - m) ** 2, 4001)
        r = np.hypot(X[:, 0], X[:, 1])
        assert r.min() >= r_in + m and r.max() <= r_out - m, (family, seed, r.min(), r.max())
        assert r.min() == pytest.approx(gp.r_min, abs=1e-9)
        assert r.max() == pytest.approx(gp.r_max, abs=1e-9)
        assert curve.length() == pytest.approx(gp.length, rel=1e-6)
        if robot == "2-link":
            check_workspace(curve, params)
            jp = joint_path(curve, params)
            assert np.all(np.isfinite(jp.q_grid)) and jp.boundary_s.size == 0
        else:
            check_chain_workspace(curve, params)
        # the near-singular families do come near their boundary
        if family == "stretch":
            assert r_out - gp.r_max <= 2.05 * m
        if family == "inner":
            assert gp.r_min - r_in <= 2.05 * m
        if family == "tangent":
            assert min(r_out - gp.r_max, gp.r_min - r_in) <= 2.05 * m


def test_families_draw_every_kind_and_directions_vary():
    kinds = {f: {generate_path(f, s).kind for s in range(40)} for f in FAMILIES}
    assert kinds["loop"] == {"circle", "ellipse", "blob"}
    assert kinds["stretch"] == kinds["inner"] == {"bump", "reach"}
    assert kinds["tangent"] == {"tangent-outer", "tangent-inner"}
    seg = [generate_path("segment", s).points for s in range(40)]
    angles = [np.arctan2(*(p[-1] - p[0])[::-1]) for p in seg]
    assert np.ptp(angles) > 5.0  # segments in every direction
    p = generate_path("segment", 3).points
    d, e = p[1:] - p[0], p[-1] - p[0]
    assert np.allclose(d[:, 0] * e[1] - d[:, 1] * e[0], 0.0, atol=1e-15)  # straight


def test_a_chain_path_has_a_redundancy_resolved_reference():
    params = example_chain(3)
    for family in ("inner", "stretch", "loop"):
        curve = generate_path(family, 0, params).curve()
        jp = chain_joint_path(curve, params, nodes=40)
        assert np.all(np.isfinite(jp.q_grid))


def test_the_same_seed_gives_the_same_path_in_another_process():
    a = generate_path("arc", 5)
    assert np.array_equal(a.points, generate_path("arc", 5).points)
    assert not np.array_equal(a.points, generate_path("arc", 6).points)
    assert not np.array_equal(a.points[:2], generate_path("segment", 5).points[:2])
    code = (
        "import numpy as np; from cobot_design.paths.generate import generated_path as g;"
        "print(repr(g('generated:arc:5').points.tobytes().hex()))"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert eval(out.stdout) == a.points.tobytes().hex()


def test_specs_are_canonical_and_malformed_ones_are_named():
    assert make_spec("segment", 17) == "generated:segment:17"
    assert str(parse_spec("generated:loop:3:scale=0.5:links=3")) == (
        "generated:loop:3:links=3:scale=0.5"
    )
    assert str(parse_spec("generated:loop:3:margin=0.005:links=2")) == "generated:loop:3"
    c = generated_curve("generated:loop:3:scale=0.5")
    assert c is generated_curve("generated:loop:3:scale=0.5")  # cached
    assert c.t_f == pytest.approx(generated_path("generated:loop:3:scale=0.5").nominal_time)
    for bad, match in [
        ("generated:blob:1", "unknown family 'blob'"),
        ("generated:arc:x", "seed must be a non-negative integer, got 'x'"),
        ("generated:arc:-1", "seed must be"),
        ("generated:arc", "expected 'generated:<family>:<seed>"),
        ("generated:arc:1:foo=2", "bad option 'foo=2'"),
        ("generated:arc:1:margin=-1", "margin must be >= 0"),
        ("generated:arc:1:scale=2", r"scale must lie in \(0, 1\]"),
        ("generated:arc:1:links=2.5", "links must be an integer"),
        ("generated:arc:1:margin=nan", "margin must be a number"),
        ("generated:arc:1:margin=0.3", "too thin"),
    ]:
        with pytest.raises(ValueError, match="generated-path spec 'generated:"):
            generated_path(bad)
        with pytest.raises(ValueError, match=match):
            generated_path(bad)


def test_resolve_path_and_simulate_take_a_spec():
    from cobot_design.simulation import simulate
    from cobot_design.simulation.run import resolve_path

    assert resolve_path("generated:arc:3") is generated_curve("generated:arc:3")
    with pytest.raises(ValueError, match="'generated:arc:zz'"):
        simulate("generated:arc:zz", t_f=0.1)


def test_threads_resolve_new_specs_at_once():
    from concurrent.futures import ThreadPoolExecutor

    # CasADi graph construction is not thread-safe: generated_curve holds CASADI_LOCK
    specs = [make_spec(f, 700 + i) for i in range(4) for f in FAMILIES]
    with ThreadPoolExecutor(4) as ex:
        curves = list(ex.map(generated_curve, specs))
    assert [c.name for c in curves] == specs
    assert len({c.key for c in curves}) == len(specs)
    assert all(generated_curve(s) is c for s, c in zip(specs, curves, strict=True))
