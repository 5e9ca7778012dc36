"""Scenarios: everything a simulated run takes except the gains, and sets of them.

A :class:`Scenario` fixes the path, the human (preset, parameter overrides, noise seed),
the sensing, the reference mode, the duration and the robot parameters of one run; a
tuner evaluates each candidate gain vector on every scenario of a :class:`ScenarioSet`.
Scenarios are plain data (JSON/TOML-safe through :meth:`Scenario.to_dict`), so they can
be sent to worker processes and written into configuration files.

Sensing is a preset of :data:`~cobot_design.simulation.settings.SENSING_PRESETS` (the one
registry of sensing presets, :class:`~cobot_design.simulation.settings.SensingSettings`
by name; ``"prototype"`` is 16384 counts/rev and velocity differences through a 30 Hz
first-order filter, ``"ideal"`` exact angles and velocities) or explicit numbers
``{"counts_per_rev": ..., "cutoff_hz": ...}`` (velocity differences); every scenario
runs the controller at ``T_s = 1 ms`` with a 10 ms first-order motor servo limited to
100 rad/s and 1e4 rad/s^2 (the experiments' presets,
:func:`cobot_design.experiments.setup.sensing_preset`; a test checks they agree).

Axes of :meth:`ScenarioSet.grid` and ranges of :meth:`ScenarioSet.sample` are named by

- a scenario field: ``path``, ``human``, ``seed``, ``sensing``, ``reference``, ``t_f``;
- ``resolution``: the encoder's counts per revolution (the filter stays the base's,
  30 Hz when the base is ideal);
- a human parameter (a scalar parameter of a registered model's law,
  :func:`~cobot_design.simulation.human.human_parameter_names`: for the built-in
  ``stiffness``, ``damping``, ``hand_damping``, ``push_force``, ``noise_std``,
  ``pace``), set in ``human_params``;
- a robot parameter symbol (:class:`~cobot_design.params.CobotParams` fields ``m1``,
  ``I2``, ``b1``, ``r_r``, ...), set in ``params`` (absolute SI values);
- any other name, if every value is a mapping of the above: such an axis sets several
  fields together, e.g. ``operator=[{"human": "leader", "reference": "time"},
  {"human": "pusher", "reference": "path"}]``.

Range spellings of :meth:`ScenarioSet.sample` (Python / TOML):

- ``(lo, hi)`` or ``{"uniform": [lo, hi]}``: uniform in ``[lo, hi]`` (integers for
  ``seed`` and ``resolution``, both ends included);
- ``[a, b, c]`` or ``{"choice": [a, b, c]}``: one of the values, equally likely (in TOML
  a two-number array is a choice: write ``{"uniform": [lo, hi]}`` for a range);
- ``("rel", tol)`` or ``{"rel": tol}``: the drawn scenario's value (Table 1 for robot
  parameters, the drawn human's for human parameters) times ``1 + u``, ``u`` uniform in
  ``[-tol, tol]``; e.g. ``{"m1": ("rel", 0.1)}`` is the mass of link 1 within +-10%.
  Fields (``path``, ``human``, ...) and mapping axes are applied before the parameters,
  so ``{"human": "all", "push_force": {"rel": 0.2}}`` varies each drawn model's own
  push (a leader's 0 N stays 0 N), while a ``uniform`` range of a human parameter sets
  it on every model drawn;
- ``path``: ``{"generate": {"families": [...], "seed": [lo, hi], "margin": m, "scale":
  x}}`` draws generated paths (:mod:`cobot_design.paths.generate`): a family equally
  likely among ``families`` (default every one of
  :data:`~cobot_design.paths.generate.FAMILIES`), a path seed uniform in ``[lo, hi]``
  (integers, both ends included; required), and the optional margin (m) and scale; the
  robot of the path is the scenario's (``links``). The scenario's path is then the
  spec, e.g. ``"generated:arc:17"``;
- ``human``: ``"all"`` draws among every model of
  :data:`~cobot_design.simulation.human.HUMANS` except ``"none"`` (which applies no
  force and never completes a path), equally likely.

A path is a preset (``"circle"``, ``"ellipse"``), a generated-path spec
``"generated:<family>:<seed>[:key=value...]"`` (canonicalised: options sorted, defaults
left out) or a waypoint file. Without ``t_f`` a generated path's run lasts
:func:`~cobot_design.paths.generate.traversal_duration` of the path and the scenario's
human (its length at the human's predicted speed, times 1.25).

Held-out sets. :meth:`ScenarioSet.split` holds out whole groups of scenarios by noise
seed, path or human model (``by``), and :func:`check_held_out` (used by the tuning
problem) refuses a held-out scenario that *coincides* with a training one: the same
path and human (model and parameters) with the same noise seed, where the seed of a
noise-free human (``noise_std = 0``, e.g. the plain ``"leader"``) does not count.
Other encoders, masses or durations on a path and operator seen in training do not
make a scenario held out.
"""

from __future__ import annotations

from ..simulation.settings import SENSING_PRESETS
from ._scenario_values import (
    MOTOR_ACCEL_LIMIT,
    MOTOR_SPEED_LIMIT,
    PATH_INDEXED_SLACK,
    ROBOT_PARAMS,
    SPLIT_AXES,
    T_S,
)
from .held_out import check_held_out, coinciding
from .scenario import Scenario
from .scenario_set import ScenarioSet

__all__ = [
    "Scenario",
    "ScenarioSet",
    "SENSING_PRESETS",
    "T_S",
    "MOTOR_SPEED_LIMIT",
    "MOTOR_ACCEL_LIMIT",
    "PATH_INDEXED_SLACK",
    "ROBOT_PARAMS",
    "SPLIT_AXES",
    "coinciding",
    "check_held_out",
]
