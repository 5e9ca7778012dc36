# %% [markdown]
# # 05: Exporting the model as C code, and checking it against Python
#
# `cobot_design.export_c` turns CasADi Functions into self-contained C99 (CasADi's code
# generator): a source and a header, an example `main.c`, a `Makefile` and a README with
# the calling convention and the work-array sizes. Evaluation allocates no memory: the
# caller passes every array. Here we export the model functions of the paper's robot
# (Table 1, parameters compiled in), compile them with the system compiler, call them
# from Python through the raw C ABI (`ctypes`) and compare with the Python model and
# with SymPy. At the end, the same for a controller and its velocity estimator.
#
# With `COBOT_FAST=1` (as in the test suite) fewer random points are checked.

# %%
import ctypes
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import sympy as sp

import cobot_design as cd

FAST = os.environ.get("COBOT_FAST") == "1"
N_POINTS = 200 if FAST else 5000
out_dir = Path(tempfile.mkdtemp(prefix="cobot_c_"))
out = cd.export_c(out_dir=out_dir)  # default: every model function, Table 1 bound
for path in out.files:
    print(path.name, path.stat().st_size, "bytes")

# %% [markdown]
# ## What was generated
# Per function: inputs, outputs (dense, column-major) and the lengths of the `arg`,
# `res`, `iw`, `w` arrays the caller must provide (read from the generated `*_work`
# functions; the header also defines them as `<f>_SZ_ARG` ... macros).

# %%
for f in out.functions:
    ins = ", ".join(f"{n}[{r}x{c}]" for n, r, c in f.inputs) or "-"
    outs = ", ".join(f"{n}[{r}x{c}]" for n, r, c in f.outputs)
    print(
        f"{f.name:22s} {ins:42s} -> {outs:22s} arg {f.sz_arg} res {f.sz_res} "
        f"iw {f.sz_iw} w {f.sz_w}"
    )

# %%
header = out.header.read_text()
print(header[: header.index("#ifndef COBOT_MODEL_H")])

# %% [markdown]
# ## Compile and load
# `cc -O2 -shared -fPIC`, then `ctypes`: a thin wrapper fills the pointer arrays
# `arg`/`res` with numpy buffers. (Without a C compiler the rest is skipped.)

# %%
CC = shutil.which("cc")
print("C compiler:", CC)
if CC:
    so = out_dir / "libcobot_model.so"
    subprocess.run(
        [CC, "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(so), str(out.source), "-lm"],
        check=True,
    )
    lib = ctypes.CDLL(str(so))
    info = {f.name: f for f in out.functions}
    PREAL = ctypes.POINTER(ctypes.c_double)

    def call_c(name, *inputs):
        """Call exported function `name` with numpy inputs; return its outputs."""
        f = info[name]
        ins = [np.ascontiguousarray(x, dtype=float).ravel(order="F") for x in inputs]
        outs = [np.zeros(r * c) for _, r, c in f.outputs]
        arg = (PREAL * max(1, f.sz_arg))(*[x.ctypes.data_as(PREAL) for x in ins])
        res = (PREAL * max(1, f.sz_res))(*[y.ctypes.data_as(PREAL) for y in outs])
        iw = (ctypes.c_longlong * max(1, f.sz_iw))()
        w = (ctypes.c_double * max(1, f.sz_w))()
        assert getattr(lib, name)(arg, res, iw, w, 0) == 0
        return [y.reshape(r, c, order="F") for y, (_, r, c) in zip(outs, f.outputs, strict=True)]

    print(call_c("mass_matrix", [0.3, 1.2])[0])

# %% [markdown]
# ## C vs the Python model and vs SymPy
# At random states: the relative error $|c - b| / \max(1, |b|)$, elementwise, for the
# mass matrix and the constrained dynamics (Eq. 1, index-reduced:
# `derivations/paper_cobot.md`, "Constrained equations of motion"). The SymPy
# reference lambdifies $M$ and solves the saddle-point system with numpy.

# %%
model = cd.numeric_model()
sym = cd.derive()
subs = sym.subs_params(cd.CobotParams().symbol_values())
M_sym = sp.lambdify(list(sym.q), sym.M.subs(subs), "numpy")
rng = np.random.default_rng(0)


def rel_err(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


if CC:
    worst = {"M C vs Python": 0.0, "M C vs SymPy": 0.0, "ddq,lam C vs Python": 0.0}
    for _ in range(N_POINTS):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        w_s, dw_s, F = rng.uniform(-50, 50, 1), rng.uniform(-500, 500, 1), rng.uniform(-30, 30, 2)
        (M_c,) = call_c("mass_matrix", q)
        worst["M C vs Python"] = max(worst["M C vs Python"], rel_err(M_c, model.mass_matrix(q)))
        worst["M C vs SymPy"] = max(worst["M C vs SymPy"], rel_err(M_c, M_sym(*q)))
        ddq_c, lam_c = call_c("constrained_dynamics", q, dq, w_s, dw_s, F)
        ddq, lam = model.constrained_dynamics(q, dq, w_s, dw_s, F)
        worst["ddq,lam C vs Python"] = max(
            worst["ddq,lam C vs Python"],
            rel_err(np.concatenate([ddq_c.ravel(), lam_c.ravel()]), np.concatenate([ddq, lam])),
        )
    for k, v in worst.items():
        print(f"{k:22s} max relative error {v:.2e} over {N_POINTS} points")
    assert max(worst.values()) <= 1e-12

# %% [markdown]
# ## The example program
# `make run` builds `main.c` against the generated code and prints every function's
# outputs at fixed inputs (`out.example_inputs`).

# %%
if CC and shutil.which("make"):
    run = subprocess.run(["make", "-s", "run"], cwd=out_dir, capture_output=True, text=True)
    print(run.stdout or run.stderr)
    line = next(ln for ln in run.stdout.splitlines() if ln.startswith("constrained_dynamics ddq"))
    ddq_example = np.array([float(v) for v in line.split()[2:]])
    ddq_py, _ = model.constrained_dynamics(*out.example_inputs["constrained_dynamics"])
    print("example ddq (C):", ddq_example, " Python:", ddq_py)
    assert rel_err(ddq_example, ddq_py) <= 1e-12

# %% [markdown]
# ## The controller on the robot
# `cobot_design.deploy.export_controller_c` writes a controller exactly as the
# simulation evaluates it, here the velocity-ratio controller (Eq. 10, the paper's
# circle gains compiled in), together with the velocity estimator of the sensing model
# (backward difference and the 30 Hz filter discretised at T_s = 1 ms) and its
# initialisation. The board's loop, each sample: read the encoders, call
# `velocity_ratio_estimator`, call `velocity_ratio_controller` with the command held
# since the last sample, clip, send to the motor.

# %%
from cobot_design.deploy import export_controller_c

ctrl_dir = out_dir / "velocity_ratio"
ctrl = export_controller_c("velocity-ratio", ctrl_dir)
for f in ctrl.functions:
    ins = ", ".join(f"{n}[{r}]" for n, r, _ in f.inputs)
    outs = ", ".join(f"{n}[{r}]" for n, r, _ in f.outputs)
    print(f"{f.name:30s} ({ins}) -> ({outs})  arg {f.sz_arg} res {f.sz_res} w {f.sz_w}")

# %% [markdown]
# Its `main.c` runs that loop over 20 recorded samples (the arm moving from Table 2's
# pose, read by 16384 counts/rev encoders) and prints `k, dq_hat, w_s_cmd`. The same
# loop evaluated by CasADi in Python must print the same numbers.


# %%
def replay(export):
    """The loop of main.c, in Python, through the exported CasADi Functions."""
    f, ex, name = export.casadi_functions, export.example, export.name
    q_all = float(ex["resolution"]) * ex["counts"]
    state = f[f"{name}_estimator_init"](q_all[0], ex["dq0"])
    A, S = model.gear_matrix()
    w_s = np.linalg.solve(S, A @ ex["dq0"])
    rows = []
    for k in range(len(ex["t"])):
        dq, state = f[f"{name}_estimator"](q_all[k], state)
        w_cmd, _ = f[f"{name}_controller"](
            q_all[k],
            dq,
            w_s,
            ex["q_d"][k],
            ex["dq_d"][k],
            ex["X_d"][k],
            ex["dX_d"][k],
            ex["t"][k],
            [],
        )
        w_s = np.clip(np.array(w_cmd).ravel(), -ex["w_max"], ex["w_max"])
        rows.append(np.r_[k, np.array(dq).ravel(), np.array(w_cmd).ravel()])
    return np.array(rows)


want = replay(ctrl)
if CC and shutil.which("make"):
    run = subprocess.run(["make", "-s", "run"], cwd=ctrl_dir, capture_output=True, text=True)
    got = np.array([[float(v) for v in ln.split()] for ln in run.stdout.splitlines()])
    print(" k   dq_hat_1   dq_hat_2   w_s_cmd (C)")
    for row in got[::4]:
        print(f"{row[0]:2.0f} {row[1]:10.5f} {row[2]:10.5f} {row[3]:10.5f}")
    print("max relative difference C vs Python:", rel_err(got, want))
    assert rel_err(got, want) <= 1e-12

# %% [markdown]
# ## The whole step on the board, and software in the loop
# `cobot_design.deploy.onboard_step` is everything the board computes each sample from
# the encoder angles: the reference along the path (here path-indexed on the ellipse:
# the simulator's nearest-point projection), the velocity estimator, the law and the
# clip to the motor limit, one function `velocity_ratio_step(q_meas, t, state) ->
# w_s_cmd`; `export_onboard_c` writes it as C with every table a `static const` array.
# `run_sil` compiles that C and runs it sample by sample against the simulated plant
# and a pushing human; `simulate` with the same settings must give the same joint
# angles.

# %%
from cobot_design.deploy import export_onboard_c, onboard_step, run_sil

T_SIL = 2.0 if FAST else 20.0
step = onboard_step("ellipse", "velocity-ratio", reference="path", t_f=T_SIL)
ob = export_onboard_c(step, out_dir / "onboard")
print(
    f"{step.function.name()}{tuple(step.function.name_in())}: state of {step.state_size}, "
    f"{ob.n_constants} constants ({8 * ob.n_constants / 1e3:.0f} kB)"
)
if CC:
    opts = {"reference": "path", "t_f": T_SIL}
    sil = run_sil("ellipse", "velocity-ratio", "pusher", **opts)
    ref = cd.simulate("ellipse", "velocity-ratio", "pusher", settings="prototype", **opts)
    print(
        f"SIL ({sil.metadata['backend']}) vs simulate: max |dq| = "
        f"{np.max(np.abs(sil.q - ref.q)):.3g} rad; final progress s_h = "
        f"{sil.progress[-1]:.4f} and {ref.progress[-1]:.4f}"
    )
    assert np.max(np.abs(sil.q - ref.q)) <= 1e-9
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.5), layout="constrained")
    ax[0].plot(ref.X[:, 0], ref.X[:, 1], lw=3, alpha=0.4, label="simulate")
    ax[0].plot(sil.X[:, 0], sil.X[:, 1], "k--", lw=1, label="SIL (C step)")
    ax[0].set(xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax[0].legend()
    ax[1].plot(ref.t, ref.w_s_cmd[:, 0], lw=3, alpha=0.4, label="simulate")
    ax[1].plot(sil.t, sil.w_s_cmd[:, 0], "k--", lw=1, label="SIL (C step)")
    ax[1].set(xlabel="t (s)", ylabel="w_s_cmd (rad/s)")
    ax[1].legend()
    plt.show()

# %% [markdown]
# ## From the command line
# `cobot-design export-c --out DIR` does the same (`--functions`, `--params robot.toml`,
# `--prefix`, `--params-as-input`, `--int-type int`, `--avoid-stack`, `--list`);
# `cobot-design export-c --controller velocity-ratio --out DIR` the controller
# (`--gains paper:ellipse`, `--gains-as-input`, `--no-estimator`, `--cutoff-hz`);
# `--controller velocity-ratio --onboard --path ellipse --reference path` the whole
# step, and `cobot-design simulate --sil ...` runs it in the loop. Its cost per sample
# on this machine is measured by `python benchmarks/bench_onboard.py`.
# The committed C of the model and of both paper controllers is in `generated/c/`.
# Timings (Python API vs CasADi batch vs compiled C vs lambdify) are measured by
# `python benchmarks/bench_model.py`.

# %%
shutil.rmtree(out_dir)
