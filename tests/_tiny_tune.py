"""The tiny `tune` configuration the CLI tests run: CMA-ES on two gains, one short
training and one held-out scenario of the circle (units: SI, gains 1/s)."""


def tiny_tune(budget: int = 13, t_f: float = 1.0) -> str:
    """The configuration's text with ``budget`` runs of ``t_f`` s each."""
    return f"""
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
base = {{ path = "circle", t_f = {t_f}, human = "noisy-leader", seed = 1 }}
[held_out]
base = {{ path = "circle", t_f = {t_f}, human = "noisy-pusher", reference = "path", seed = 2 }}
"""


#: The default: 13 runs of 1 s.
TINY = tiny_tune()
