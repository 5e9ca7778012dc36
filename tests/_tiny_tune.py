"""The tiny `tune` configuration the CLI tests run: the one the soak and the attack
script use (``benchmarks/_tiny_tune.py``), CMA-ES on two gains, one short training and
one held-out scenario of the circle (units: SI, gains 1/s)."""

from pathlib import Path

from benchmarks._tiny_tune import tune_config


def tiny_tune(budget: int = 13, t_f: float = 1.0) -> str:
    """The configuration's text with ``budget`` runs of ``t_f`` s each."""
    return tune_config(t_f=t_f, budget=budget)


#: The default: 13 runs of 1 s.
TINY = tiny_tune()


def finished_tiny_run(root: Path) -> tuple[Path, Path]:
    """``(config, out)`` of :data:`TINY` written in ``root`` and tuned to its end there."""
    from cobot_design.cli import main

    config, out = root / "tune.toml", root / "out"
    config.write_text(TINY)
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 0
    return config, out
