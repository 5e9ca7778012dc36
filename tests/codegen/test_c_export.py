"""Exported C code, compiled with the system compiler, vs CasADi and SymPy.

Agreement criterion: ``|c - b| <= 1e-12 * max(1, |b|)`` elementwise, ``c`` the compiled
C value and ``b`` the reference (CasADi's virtual machine, or SymPy ``lambdify``; for
``constrained_dynamics`` the SymPy reference solves the saddle-point system with
LAPACK, a different algorithm: worst observed error 7e-14 on that scale over 2000
points). 1000 random points per function, fixed seed.

The C code is compiled once per module (``cc -std=c99 -pedantic -Wall -Werror -O2
-shared -fPIC``) and called through ctypes, i.e. through the raw C ABI, without CasADi.
"""

import ctypes
import re
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from cobot_design import ChainParams, CobotParams, GearParams, LinkParams, export_c, numeric_model
from cobot_design.codegen import model_function_names
from tests._sympy_reference import random_inputs, sympy_reference
from tests.codegen._clib import CC, CFLAGS, CLib, _compile, needs_cc

RTOL = 1e-12
N_POINTS = 1000


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    return export_c(out_dir=tmp_path_factory.mktemp("c_export") / "out")


@pytest.fixture(scope="module")
def clib(exported, tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler: `cc` is not on PATH")
    return CLib(_compile(exported, tmp_path_factory.mktemp("build")), exported)


def test_files_and_header(exported):
    names = {p.name for p in exported.out_dir.iterdir()}
    assert names == {"cobot_model.c", "cobot_model.h", "main.c", "Makefile", "README.md"}
    assert {p.name for p in exported.files} == names  # no temporary files left behind
    src = exported.source.read_text()
    hdr = exported.header.read_text()
    assert re.findall(r"#include\s*<([^>]+)>", src) == ["math.h"]  # self-contained
    assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", src)  # no heap
    assert hdr.index("#ifndef COBOT_MODEL_H") < hdr.index("int mass_matrix(")
    assert hdr.rstrip().endswith("#endif /* COBOT_MODEL_H */")
    assert [f.name for f in exported.functions] == model_function_names()
    readme = (exported.out_dir / "README.md").read_text()
    for f in exported.functions:
        assert f"| `{f.name}` |" in readme
        assert f"int {f.name}(const casadi_real** arg" in hdr
    assert "r_s=0.0075" in hdr and "r_s=0.0075" in readme  # the compiled-in values


def test_work_sizes_documented_and_true(exported, clib):
    hdr = exported.header.read_text()
    for info in exported.functions:
        sizes = (info.sz_arg, info.sz_res, info.sz_iw, info.sz_w)
        assert clib.work(info.name) == sizes
        for key, value in zip(("SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W"), sizes, strict=True):
            m = re.search(rf"#define {info.name}_{key} (\d+)", hdr)
            assert m and int(m.group(1)) == value, (info.name, key)
        assert info.sz_arg >= len(info.inputs) and info.sz_res >= len(info.outputs)


def _eval(f, args):
    """Evaluate a casadi.Function on numeric inputs; always a list of numpy arrays."""
    return [np.array(v) for v in f.call([ca.DM(np.asarray(a, dtype=float)) for a in args])]


def _assert_close(got, want, what):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, what
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    assert np.all(err <= RTOL), f"{what}: max scaled error {err.max():.3g}"


def test_c_matches_casadi_and_sympy_at_1000_points(clib):
    model = numeric_model()
    refs = sympy_reference(CobotParams())
    rng = np.random.default_rng(2026)
    assert set(refs) == set(clib.info)
    for name in clib.info:
        f = model.function(name)
        n = N_POINTS if f.n_in() else 1
        inputs = random_inputs(f, rng, n)
        # CasADi: one batched evaluation of all points
        batch = _eval(f.map(n), [x.T for x in inputs])
        outs = clib.info[name].outputs
        c_all = [np.empty((n, r * c)) for _, r, c in outs]
        sp_all = [np.empty((n, r * c)) for _, r, c in outs]
        for k in range(n):
            args = [x[k] for x in inputs]
            ref = refs[name](*args)
            for j, c_val in enumerate(clib(name, *args)):
                c_all[j][k] = c_val
                sp_all[j][k] = np.asarray(ref[j], dtype=float).ravel(order="F")
        for j, (oname, _, c) in enumerate(outs):
            # CasADi's map stacks the outputs horizontally: point k is columns k*c..k*c+c-1
            ca_all = np.stack(
                [batch[j][:, k * c : (k + 1) * c].ravel(order="F") for k in range(n)]
            )
            _assert_close(c_all[j], ca_all, f"{name}.{oname} C vs CasADi")
            _assert_close(c_all[j], sp_all[j], f"{name}.{oname} C vs SymPy")


def _build_and_run_example(out, model, work):
    """Copy the export to ``work``, ``make`` it, run ./example, compare with ``model``."""
    shutil.copytree(out.out_dir, work)
    build = subprocess.run(
        ["make", f"CC={CC}", f"CFLAGS={' '.join(CFLAGS)}"],
        cwd=work,
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    assert (work / f"lib{out.name}.a").is_file() and (work / f"lib{out.name}.so").is_file()
    run = subprocess.run(["./example"], cwd=work, capture_output=True, text=True, check=True)
    printed = {}
    for line in run.stdout.splitlines():
        fn, oname, *vals = line.split()
        printed[(fn, oname)] = np.array([float(v) for v in vals])
    for info in out.functions:
        f = model.function(info.name)
        outs = _eval(f, [np.reshape(x, -1) for x in out.example_inputs[info.name]])
        for (oname, _, _), want in zip(info.outputs, outs, strict=True):
            got = printed.pop((info.name, oname))
            _assert_close(got, want.ravel(order="F"), f"example {info.name}.{oname}")
    assert not printed
    # clean removes everything the build made
    subprocess.run(["make", "clean"], cwd=work, check=True, capture_output=True)
    assert {p.name for p in work.iterdir()} == {p.name for p in out.files}


needs_make = pytest.mark.skipif(shutil.which("make") is None, reason="`make` is not on PATH")


@needs_cc
@needs_make
def test_example_builds_with_makefile_and_runs(exported, tmp_path):
    _build_and_run_example(exported, numeric_model(), tmp_path / "example")


@needs_cc
@needs_make
@pytest.mark.parametrize("n_links", [1, 3])
def test_other_chains_export_and_run(n_links, tmp_path):
    # N = 1 has empty gear inputs/outputs (w_s, dw_s, lambda, A, S): must stay valid C99
    links = tuple(LinkParams(0.3 - 0.05 * i, 0.1, 1.0, 0.01) for i in range(n_links))
    gears = tuple(GearParams(0.03, 0.01) for _ in range(n_links - 1))
    params = ChainParams(links, gears, name=f"chain{n_links}")
    out = export_c(out_dir=tmp_path / "out", params=params)
    assert [f.name for f in out.functions] == model_function_names(params)
    _build_and_run_example(out, numeric_model(params), tmp_path / "example")


@needs_cc
def test_parameters_as_input_prefix_int_and_avoid_stack(tmp_path):
    out = export_c(
        ["mass_matrix", "constrained_dynamics"],
        tmp_path / "p",
        name="cobot_p",
        bind_params=False,
        prefix="cobot_",
        int_type="int",
        avoid_stack=True,
    )
    assert [f.name for f in out.functions] == ["cobot_mass_matrix", "cobot_constrained_dynamics"]
    assert out.functions[0].inputs[-1][0] == "p"
    assert out.functions[1].sz_w > 0  # intermediates moved into w
    assert "#define casadi_int int" in out.header.read_text()
    lib = CLib(_compile(out, tmp_path), out, int_type="int")
    model = numeric_model()
    rng = np.random.default_rng(4)
    for name in ("mass_matrix", "constrained_dynamics"):
        f = model.functions[name]
        bound = model.function(name)
        info = lib.info[f"cobot_{name}"]
        assert lib.work(info.name) == (info.sz_arg, info.sz_res, info.sz_iw, info.sz_w)
        inputs = random_inputs(bound, rng, 200)
        for k in range(200):
            p = model.p * rng.uniform(0.8, 1.2, model.p.size)  # other robots, same code
            args = [x[k] for x in inputs]
            c_out = lib(f"cobot_{name}", *args, p)
            want = [v.ravel(order="F") for v in _eval(f, [*args, p])]
            for got, w in zip(c_out, want, strict=True):
                _assert_close(got, w, f"{name} with p as input")


@needs_cc
@needs_make
def test_parameters_as_input_example_feeds_the_robots_parameters(tmp_path):
    """Issue 11: main.c fed the pattern values as p (negative lengths): M11 < 0."""
    out = export_c(["mass_matrix", "forward_kinematics"], tmp_path / "p", bind_params=False)
    model = numeric_model()
    for name in ("mass_matrix", "forward_kinematics"):
        np.testing.assert_array_equal(out.example_inputs[name][-1], model.p)
    work = tmp_path / "build"
    shutil.copytree(out.out_dir, work)
    subprocess.run(
        ["make", f"CC={CC}", f"CFLAGS={' '.join(CFLAGS)}"],
        cwd=work,
        capture_output=True,
        check=True,
    )
    run = subprocess.run(
        ["make", "-s", "run"], cwd=work, capture_output=True, text=True, check=True
    )
    printed = {
        tuple(ln.split()[:2]): np.array([float(v) for v in ln.split()[2:]])
        for ln in run.stdout.splitlines()
        if ln.startswith(("mass", "forward"))
    }
    q = np.array(out.example_inputs["mass_matrix"][0])
    M = printed[("mass_matrix", "M")].reshape(2, 2, order="F")
    assert M[0, 0] > 0 and np.all(np.linalg.eigvalsh(M) > 0)  # a mass matrix
    _assert_close(M.ravel(order="F"), model.mass_matrix(q).ravel(order="F"), "M with p = robot")
    X = printed[("forward_kinematics", next(k for f, k in printed if f == "forward_kinematics"))]
    _assert_close(X, np.ravel(model.forward_kinematics(q), order="F"), "X with p = robot")


@needs_cc
def test_any_casadi_function_and_float(tmp_path):
    # a generic MX Function with a linear solve (as controllers may have) exports too
    A = ca.MX.sym("A", 3, 3)
    b = ca.MX.sym("b", 3)
    lin = ca.Function("lin_solve", [A, b], [ca.solve(A, b)], ["A", "b"], ["x"])
    out = export_c([lin], tmp_path / "g", name="generic")
    assert "Model of" not in out.header.read_text()  # no robot parameters involved
    lib = CLib(_compile(out, tmp_path), out)
    rng = np.random.default_rng(8)
    for _ in range(100):
        Am = rng.normal(size=(3, 3)) + 3 * np.eye(3)
        bv = rng.normal(size=3)
        (x,) = lib("lin_solve", Am, bv)
        _assert_close(x, np.linalg.solve(Am, bv), "lin_solve")
    # single precision: float arithmetic, ~1e-7 relative per operation
    outf = export_c("mass_matrix", tmp_path / "f", name="cobot_f", real_type="float")
    libf = CLib(_compile(outf, tmp_path), outf, real=ctypes.c_float)
    m = numeric_model()
    for q in rng.uniform(-np.pi, np.pi, size=(50, 2)):
        (M,) = libf("mass_matrix", q)
        np.testing.assert_allclose(M, m.mass_matrix(q).ravel(order="F"), rtol=1e-5, atol=0)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"functions": ["inverse_dynamics"]}, "unknown model function 'inverse_dynamics'"),
        ({"functions": [42]}, "must be casadi.Function objects or model function names"),
        ({"functions": []}, "at least one function"),
        ({"functions": ["mass_matrix", "mass_matrix"]}, "'mass_matrix' is exported twice"),
        ({"functions": ["jacobian_det"], "params": "paper"}, "params must be CobotParams"),
        ({"name": "cobot-model"}, "name must be a C identifier"),
        ({"prefix": "1x"}, "prefix must be empty or a C identifier"),
        ({"real_type": "long double"}, "real_type must be 'double' or 'float'"),
        ({"int_type": "int; evil()"}, "int_type must be a C integer type"),
        ({"functions": ["mass_matrix"], "name": "mass_matrix"}, "clashes with the file name"),
    ],
)
def test_bad_arguments(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        export_c(out_dir=tmp_path / "x", **kwargs)
    assert not (tmp_path / "x").exists()  # nothing written on error


def test_bad_function_names_and_sparse(tmp_path):
    x = ca.SX.sym("x", 2)
    with pytest.raises(ValueError, match="'int' is not a usable C identifier"):
        export_c(ca.Function("int", [x], [x]), tmp_path)
    with pytest.raises(ValueError, match="output 'o0' of 'd' is sparse"):
        export_c(ca.Function("d", [x], [ca.sparsify(ca.diag(x))]), tmp_path)
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        export_c("mass_matrix", tmp_path / "file")


def test_export_is_deterministic(tmp_path):
    a = export_c(out_dir=tmp_path / "a")
    b = export_c(out_dir=tmp_path / "b")
    for fa, fb in zip(a.files, b.files, strict=True):
        assert fa.read_bytes() == fb.read_bytes(), fa.name


def test_heap_allocating_code_is_refused(tmp_path, monkeypatch):
    # No model function allocates; pretend the generated function body casadi_f0
    # were an allocator, to check that the refusal names it and writes nothing.
    from cobot_design.codegen import c_export

    monkeypatch.setattr(c_export, "_HEAP", re.compile(r"\b(casadi_f0)\s*\("))
    with pytest.raises(ValueError, match="calls casadi_f0: it would allocate heap memory"):
        export_c("mass_matrix", tmp_path / "h")
    assert not (tmp_path / "h").exists()


EVIL_NAMES = ["../../evil", "/tmp/evil", "a b", "x */ int injected_symbol = 42; /*", "_x", ""]


@pytest.mark.parametrize("name", EVIL_NAMES)
def test_name_that_is_no_identifier_writes_nothing(tmp_path, name):
    out = tmp_path / "a" / "b"
    with pytest.raises(ValueError, match="name must be a C identifier and file stem"):
        export_c(["mass_matrix"], out, name=name)
    assert not any(tmp_path.rglob("*"))  # nothing inside, nothing outside --out


@needs_cc
def test_chain_name_cannot_inject_c(tmp_path):
    """Issue 9 item 5: the name reached the header's comment unescaped and became live C.

    The name is validated when the chain is built; here validation is bypassed to check
    the header escapes it anyway (defence in depth).
    """
    link = LinkParams(0.3, 0.1, 1.0, 0.01)
    chain = ChainParams((link, link), (GearParams(0.03, 0.01),), name="ok")
    object.__setattr__(chain, "name", "x */ int injected_symbol = 42; /*")
    out = export_c(["mass_matrix"], tmp_path, params=chain)
    header = out.header.read_text()
    assert "int injected_symbol" in header and "*/ int injected_symbol" not in header
    probe = tmp_path / "probe.c"
    probe.write_text(f'#include "{out.header.name}"\nint probe(void) {{ return 0; }}\n')
    obj = tmp_path / "probe.o"
    subprocess.run([CC, *CFLAGS, "-c", "-o", str(obj), str(probe)], check=True, cwd=tmp_path)
    nm = shutil.which("nm")
    if nm is not None:
        symbols = subprocess.run([nm, str(obj)], capture_output=True, text=True, check=True)
        assert "injected_symbol" not in symbols.stdout
