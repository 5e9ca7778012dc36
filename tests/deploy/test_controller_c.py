"""Exported controllers, compiled with the system compiler, vs the Python controllers.

Agreement criterion: ``|c - b| <= 1e-12 * max(1, |b|)`` elementwise, ``c`` the compiled
C value (through ctypes, the raw C ABI) and ``b`` the controller's
``Controller.function`` evaluated by CasADi (what the simulation and tuning use).
1000 random states per controller (fixed seed), among them exact singular poses
(q2 = 0, pi, -pi, 2 pi), joints at rest, desired velocities zero and huge speeds, where
every controller is written to stay finite. Skipped without a C compiler.
"""

import ctypes
import re
import subprocess

import numpy as np
import pytest

from cobot_design import numeric_model
from cobot_design.control.registry import CONTROLLERS, get_controller
from cobot_design.deploy import default_sensors, export_controller_c
from cobot_design.experiments.setup import sensing_preset
from tests.codegen._clib import CC, CFLAGS, CLib, _compile, needs_cc

RTOL = 1e-12
N_POINTS = 1000
PAPER = ("velocity-ratio", "classical")


@pytest.fixture(scope="module")
def model():
    return numeric_model()


@pytest.fixture(scope="module")
def states(model):
    return _states(model, N_POINTS, seed=2026)


def _states(model, n, seed):
    """Random controller inputs (rows are samples) with the special cases of the docstring."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2 * np.pi, 2 * np.pi, (n, 2))
    dq = rng.normal(0, 2, (n, 2))
    q_d = q + rng.normal(0, 0.2, (n, 2))
    dq_d = rng.normal(0, 2, (n, 2))
    k = n // 10
    q[:k, 1] = rng.choice([0.0, np.pi, -np.pi, 2 * np.pi], k)  # exact singular poses
    q_d[:k] = q[:k]
    dq[k : 2 * k] = 0.0  # human at rest
    dq[2 * k : 3 * k, 0] = 0.0  # one joint at rest
    dq[3 * k : 4 * k, 1] = 0.0
    dq_d[4 * k : 5 * k] = 0.0  # desired at rest
    dq[5 * k : 6 * k] = 0.0  # everything at rest, at a singular pose
    dq_d[5 * k : 6 * k] = 0.0
    q[5 * k : 6 * k, 1] = np.pi
    dq[6 * k : 7 * k] *= 1e6  # huge speeds
    dq[7 * k : 8 * k] *= 1e-9  # nearly at rest
    fk = model.function("forward_kinematics").map(n)
    X_d = np.array(fk(q_d.T)).T + rng.normal(0, 0.01, (n, 2))
    dX_d = rng.normal(0, 0.05, (n, 2))
    dX_d[4 * k : 6 * k] = 0.0
    return {
        "q": q,
        "dq": dq,
        "w_s": rng.normal(0, 5, (n, 1)),
        "q_d": q_d,
        "dq_d": dq_d,
        "X_d": X_d,
        "dX_d": dX_d,
        "t": rng.uniform(0, 10, (n, 1)),
    }


def _reference(controller, model, states, gains):
    """Controller.function evaluated by CasADi on the batch (one mapped call)."""
    f = controller.function(model)
    n = states["q"].shape[0]
    args = {k: v.T for k, v in states.items()}
    args["gains"] = gains.T
    args["memory"] = np.zeros((controller.n_memory, n))
    out = f.map(n)(**args)
    return np.array(out["w_s_cmd"]).T


def _c_eval(lib, name, states, gains, gains_as_input, n_memory, real=ctypes.c_double):
    """Call ``NAME_controller`` once per state through the C ABI (buffers set up once)."""
    fname = f"{name}_controller"
    keys = ["q", "dq", "w_s", "q_d", "dq_d", "X_d", "dX_d", "t"]
    cols = [states[k] for k in keys] + ([gains] if gains_as_input else [])
    cols.append(np.zeros((states["q"].shape[0], n_memory)))
    dtype = np.float64 if real is ctypes.c_double else np.float32
    bufs = [np.zeros(max(1, c.shape[1]), dtype=dtype) for c in cols]
    out = np.zeros(1, dtype=dtype)
    info = lib.info[fname]
    preal = ctypes.POINTER(real)
    arg = (preal * max(1, info.sz_arg))(*[b.ctypes.data_as(preal) for b in bufs])
    res = (preal * max(1, info.sz_res))(out.ctypes.data_as(preal))
    iw = (lib.int * max(1, info.sz_iw))()
    w = (real * max(1, info.sz_w))()
    fn = getattr(lib.lib, fname)
    rows = np.empty((states["q"].shape[0], 1))
    for i in range(rows.shape[0]):
        for b, c in zip(bufs, cols, strict=True):
            b[: c.shape[1]] = c[i]
        assert fn(arg, res, iw, w, 0) == 0
        rows[i] = out
    return rows


def _assert_close(got, want, what):
    assert got.shape == want.shape, what
    assert np.all(np.isfinite(got)), f"{what}: non-finite C output"
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    assert np.all(err <= RTOL), f"{what}: max scaled error {err.max():.3g}"


# the paper's two with gains compiled in, and every registered controller with gains as
# input, the test stimuli (hold-ratio, ...) included: a new one is covered unlisted
STUDY = sorted(CONTROLLERS)
CASES = [(c, False) for c in PAPER] + [(c, True) for c in STUDY]


@needs_cc
@pytest.mark.parametrize(("name", "gains_as_input"), CASES)
def test_c_controller_matches_python_at_1000_states(model, states, tmp_path, name, gains_as_input):
    ctrl = get_controller(name)
    out = export_controller_c(
        ctrl,
        tmp_path / "out",
        model=model,
        gains_as_input=gains_as_input,
        sensors=None,
        example=False,
    )
    lib = CLib(_compile(out, tmp_path), out)
    rng = np.random.default_rng(7)
    if gains_as_input:  # gains vary too: the controller's defaults scaled by 0.5 .. 2
        gains = ctrl.gains * rng.uniform(0.5, 2.0, (N_POINTS, len(ctrl.gains)))
    else:
        gains = np.tile(ctrl.gains, (N_POINTS, 1))
    want = _reference(ctrl, model, states, gains)
    assert np.all(np.isfinite(want))
    got = _c_eval(lib, out.name, states, gains, gains_as_input, ctrl.n_memory)
    _assert_close(got, want, f"{name} C vs CasADi")


def test_header_and_readme_document_every_argument(tmp_path):
    out = export_controller_c("velocity-ratio", tmp_path, gains=[0.1, 0.2, 0.01, 0.02])
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"velocity_ratio.c", "velocity_ratio.h", "main.c", "Makefile", "README.md"}
    assert [f.name for f in out.functions] == [
        "velocity_ratio_controller",
        "velocity_ratio_estimator",
        "velocity_ratio_estimator_init",
    ]
    ctl = out.functions[0]
    assert [i[0] for i in ctl.inputs] == [
        "q",
        "dq",
        "w_s",
        "q_d",
        "dq_d",
        "X_d",
        "dX_d",
        "t",
        "memory",
    ]
    assert [o[0] for o in ctl.outputs] == ["w_s_cmd", "memory_next"]
    src, hdr = out.source.read_text(), out.header.read_text()
    readme = (tmp_path / "README.md").read_text()
    assert re.findall(r"#include\s*<([^>]+)>", src) == ["math.h"]
    assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", src)
    for sig in ("q", "dq", "w_s", "q_d", "dq_d", "X_d", "dX_d", "t", "memory", "w_s_cmd"):
        assert re.search(rf"\*   {sig}\s+\[\d\] ", hdr), sig
        assert f"| `{sig}` |" in readme, sig
    assert "gains compiled in: K11=0.1, K12=0.2, K21=0.01, K22=0.02" in hdr
    assert "rad/s" in hdr and "T_s = 0.001 s" in hdr
    for f in out.functions:
        assert f"| `{f.name}` |" in readme
    # gains as input: documented with units, in the argument order
    out2 = export_controller_c("classical", tmp_path / "g", gains_as_input=True)
    hdr2 = out2.header.read_text()
    assert "t, gains, memory  ->  w_s_cmd, memory_next" in hdr2
    assert "G_V1 [-], G_V2 [-], G_R1 [1/m], G_R2 [1/m]" in hdr2
    assert out2.functions[0].inputs[8] == ("gains", 4, 1)


def test_defaults_are_the_prototype_sensing_preset():
    preset = sensing_preset("prototype")
    assert preset["sensors"] == default_sensors()
    assert preset["T_s"] == 1e-3
    assert preset["motor"].speed_limit == 100.0


def test_rejects_bad_arguments(tmp_path):
    from cobot_design.simulation import Sensors

    with pytest.raises(ValueError, match="unknown controller"):
        export_controller_c("nope", tmp_path)
    with pytest.raises(ValueError, match="must have 4 entries"):
        export_controller_c("velocity-ratio", tmp_path, gains=[1.0])
    with pytest.raises(ValueError, match="no velocity estimator"):
        export_controller_c("velocity-ratio", tmp_path, sensors=Sensors.ideal())
    with pytest.raises(ValueError, match="T_s"):
        export_controller_c("velocity-ratio", tmp_path, T_s=0.0)


@pytest.mark.parametrize("name", ["../../evil", "/tmp/evil", "x */ int injected_symbol = 42;"])
def test_name_that_is_no_identifier_writes_nothing(tmp_path, name):
    """Issue 9 items 5, 6: ``export-c --name ../../evil`` reached CasADi and file names."""
    out = tmp_path / "a" / "b"
    with pytest.raises(ValueError, match="name must be a C identifier and file stem"):
        export_controller_c("velocity-ratio", out, name=name)
    assert not any(tmp_path.rglob("*"))


@pytest.mark.parametrize("cutoff", [float("nan"), -5.0, float("inf"), 0.0])
def test_estimator_cutoff_must_be_positive_and_finite(tmp_path, cutoff):
    """Issue 9 item 12: ``--cutoff-hz nan`` or ``-5`` silently exported no filter."""
    from cobot_design.simulation import Sensors

    with pytest.raises(ValueError, match=r"filter cut-off frequency \(Hz\) must be"):
        export_controller_c("velocity-ratio", tmp_path, sensors=Sensors.encoder(16384, cutoff))


def _replay_example(out, w_max):
    """The loop of main.c, evaluated by CasADi: per sample dq_hat and w_s_cmd."""
    f = out.casadi_functions
    ex, name = out.example, out.name
    ctl = f[f"{name}_controller"]
    if "counts" in ex:
        q_all = float(ex["resolution"]) * ex["counts"].astype(float)
    else:
        q_all = ex["q_meas"]
    est = f.get(f"{name}_estimator")
    state = np.array(f[f"{name}_estimator_init"](q_all[0], ex["dq0"])).ravel() if est else None
    model = numeric_model()
    A, S = model.gear_matrix()
    w_s = np.linalg.solve(S, A @ ex["dq0"])
    mem = np.zeros(ctl.numel_in("memory"))
    rows = []
    for k in range(len(ex["t"])):
        q = q_all[k]
        if est is not None:
            dq, state = (np.array(v).ravel() for v in est(q, state))
        else:
            dq = ex["dq_true"][k]
        args = [q, dq, w_s, ex["q_d"][k], ex["dq_d"][k], ex["X_d"][k], ex["dX_d"][k], ex["t"][k]]
        if out.gains_as_input:
            args.append(out.gains)
        args.append(mem)
        w_cmd, mem_next = (np.array(v).ravel() for v in ctl(*args))
        w_s = np.clip(w_cmd, -w_max, w_max)
        mem = mem_next
        rows.append(np.r_[k, dq, w_cmd])
    return np.array(rows)


@needs_cc
@pytest.mark.parametrize(
    ("name", "gains_as_input", "with_estimator"),
    [("velocity-ratio", False, True), ("classical", True, True), ("cartesian", False, False)],
)
def test_example_board_loop_runs_and_matches_python(
    tmp_path, name, gains_as_input, with_estimator
):
    out = export_controller_c(
        name,
        tmp_path / "src",
        gains_as_input=gains_as_input,
        sensors="default" if with_estimator else None,
    )
    work = tmp_path / "src"
    build = subprocess.run(
        [
            "make",
            f"CC={CC}",
            f"CFLAGS={' '.join(CFLAGS)}",
            "example",
        ],
        cwd=work,
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    run = subprocess.run(["./example"], cwd=work, capture_output=True, text=True, check=True)
    got = np.array([[float(x) for x in line.split()] for line in run.stdout.splitlines()])
    want = _replay_example(out, float(out.example["w_max"]))
    assert got.shape == want.shape == (20, 4)
    _assert_close(got, want, f"{name} main.c vs CasADi")
    assert np.ptp(got[:, 3]) > 0 or name == "hold-ratio"  # the command reacts to the samples


@needs_cc
def test_float_export_velocity_ratio_everywhere_jacobian_laws_only_off_singularity(
    model, states, tmp_path
):
    """``real_type="float"`` (a single-precision FPU): what precision the board keeps.

    Observed over these 1000 states: velocity ratio within 1e-6 (scaled) everywhere,
    singular poses included; classical within 1e-4 where |sin q2| > 0.01, but wrong by
    up to 1e11 at the exact singular poses: in float, q2 = pi is not representable, so
    det J = L1 L2 sin q2 is about 6e-9 m^2, above the regularisation eps_J = 1e-9 m^2
    that double precision relies on there. A float board needs eps_J >~ 1e-6 for the
    Jacobian-inverse laws; the velocity-ratio law needs no such care.
    """
    away = np.abs(np.sin(states["q"][:, 1])) > 0.01
    for name, tol, where in (
        ("velocity-ratio", 1e-5, np.ones_like(away)),
        ("classical", 1e-3, away),
    ):
        ctrl = get_controller(name)
        out = export_controller_c(
            ctrl, tmp_path / name, model=model, sensors=None, example=False, real_type="float"
        )
        lib = CLib(_compile(out, tmp_path / name), out, real=ctypes.c_float)
        gains = np.tile(ctrl.gains, (N_POINTS, 1))
        want = _reference(ctrl, model, states, gains)
        got = _c_eval(lib, out.name, states, gains, False, 0, real=ctypes.c_float)
        assert np.all(np.isfinite(got))
        err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
        assert err[where].max() <= tol, f"{name} float: {err[where].max():.3g}"
    assert err[~away].max() > 1.0  # classical at the singular poses: documented above
