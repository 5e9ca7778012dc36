# %% [markdown]
# # 05: Exporting the model as C code, and checking it against Python
#
# `cobot_design.export_c` turns CasADi Functions into self-contained C99 (CasADi's code
# generator): a source and a header, an example `main.c`, a `Makefile` and a README with
# the calling convention and the work-array sizes. Evaluation allocates no memory: the
# caller passes every array. Here we export the model functions of the paper's robot
# (Table 1, parameters compiled in), compile them with the system compiler, call them
# from Python through the raw C ABI (`ctypes`) and compare with the Python model and
# with SymPy. The same exporter will take the controllers.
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
    print(f"{f.name:22s} {ins:42s} -> {outs:22s} arg {f.sz_arg} res {f.sz_res} "
          f"iw {f.sz_iw} w {f.sz_w}")  # fmt: skip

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
# ## From the command line
# `cobot-design export-c --out DIR` does the same (`--functions`, `--params robot.toml`,
# `--prefix`, `--params-as-input`, `--int-type int`, `--avoid-stack`, `--list`).
# Timings (Python API vs CasADi batch vs compiled C vs lambdify) are measured by
# `python benchmarks/bench_model.py`.

# %%
shutil.rmtree(out_dir)
