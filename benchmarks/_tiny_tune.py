"""The tiny `tune` run that the soak and the attack script interrupt, resume and attack.

Plain data, no import of the package: ``benchmarks/attack_inputs.py`` runs another
checkout's CLI in child processes (``--repo``).
"""

#: Files a finished `tune` leaves in ``--out`` (``cobot_design.cli._tune.OUTPUTS``).
TUNE_OUTPUTS = (
    "gains.json",
    "history.json",
    "validation.json",
    "convergence.png",
    "sensitivity.png",
)

#: A CMA-ES tuning of two gains on one short training and one held-out scenario;
#: ``{path}`` is a TOML value (a quoted name or file), ``{t_f}`` the runs' duration, s,
#: ``{budget}`` the runs of the search.
TUNE_CONFIG = """
controller = "velocity-ratio"
method = "cma"
budget = {budget}
[variables.K11]
lower = 1e-3
upper = 20.0
start = 0.0752
[variables.K21]
lower = 1e-4
upper = 2.0
start = 0.005
[train]
base = {{ path = {path}, t_f = {t_f}, human = "noisy-leader", seed = 1 }}
[held_out]
base = {{ path = {path}, t_f = {t_f}, human = "noisy-pusher", reference = "path", seed = 2 }}
"""


def tune_config(
    path: str = '"circle"', t_f: float = 1.0, extra: str = "", budget: int = 13
) -> str:
    """The tiny configuration's text, with ``extra`` TOML lines before it."""
    return extra + TUNE_CONFIG.format(path=path, t_f=t_f, budget=budget)
