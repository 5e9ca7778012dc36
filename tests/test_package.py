"""Names of the package: a public function does not hide the module it lives in."""

import importlib
import pkgutil
import types

import cobot_design

# Known clashes (function and module share a name): the module is reachable only through
# sys.modules. Listed so that no new one appears; simulation.simulate was one (now run.py).
KNOWN = {
    ("cobot_design.analysis", "manipulability"),
    ("cobot_design.codegen", "sympy_to_casadi"),
    ("cobot_design.experiments", "reproduce"),
    ("cobot_design.symbolic", "derive"),
}


def test_no_new_public_name_shadows_a_submodule():
    clashes = set()
    for info in pkgutil.walk_packages(cobot_design.__path__, "cobot_design."):
        if not info.ispkg:
            continue
        pkg = importlib.import_module(info.name)
        subs = {s.name for s in pkgutil.iter_modules(pkg.__path__)}
        clashes |= {(info.name, n) for n in getattr(pkg, "__all__", ()) if n in subs}
    assert clashes == KNOWN


def test_simulation_simulate_is_the_function_and_run_the_module():
    import cobot_design.simulation as sim

    assert callable(sim.simulate) and not isinstance(sim.simulate, types.ModuleType)
    run = importlib.import_module("cobot_design.simulation.run")
    assert isinstance(run, types.ModuleType) and run.simulate is sim.simulate
