"""The tiny `tune` configuration the CLI tests run: the one the soak and the attack
script use (``benchmarks/_tiny_tune.py``), CMA-ES on two gains, one short training and
one held-out scenario of the circle (units: SI, gains 1/s)."""

from benchmarks._tiny_tune import tune_config


def tiny_tune(budget: int = 13, t_f: float = 1.0) -> str:
    """The configuration's text with ``budget`` runs of ``t_f`` s each."""
    return tune_config(t_f=t_f, budget=budget)


#: The default: 13 runs of 1 s.
TINY = tiny_tune()
