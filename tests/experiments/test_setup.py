import pytest

from cobot_design.experiments.setup import EXPERIMENTS, as_experiment


def test_as_experiment_checks_the_name():
    assert [as_experiment(e) for e in ("circle", "ellipse")] == list(EXPERIMENTS)
    with pytest.raises(ValueError, match=r"experiment must be one of .* got 'square'"):
        as_experiment("square")
