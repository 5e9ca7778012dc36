"""The run-settings object: presets defined once, validation, TOML, recorded in results."""

from __future__ import annotations

import dataclasses
import json
import math

import control
import numpy as np
import pytest

from cobot_design.simulation import (
    Motor,
    Sensors,
    SimulationResult,
    get_human,
    prepare,
    rollout_function,
    simulate,
    simulate_batch,
)
from cobot_design.simulation.result import ARRAY_FIELDS
from cobot_design.simulation.settings import (
    PRESETS,
    LimitSettings,
    LoggingSettings,
    MotorSettings,
    ReferenceSettings,
    RunSettings,
    SensingSettings,
    TimingSettings,
    load_settings,
    preset,
    save_settings,
    settings_of,
)
from cobot_design.simulation.vocabulary import RenamedWarning
from tools.generate_c import version_mismatch

# The presets as each place defined them before there was one definition (issue 12):
# experiments/setup.py, deploy/controller_c.py, cli/_simulate.py, cli/_export_c.py and
# tuning/scenarios.py all spelled out these numbers.
OLD_PROTOTYPE = {
    "sensors": Sensors.encoder(16384, 30.0),
    "motor": Motor(speed_limit=100.0, accel_limit=1.0e4),
    "T_s": 1e-3,
}
OLD_IDEAL = {
    "sensors": Sensors.ideal(),
    "motor": Motor(speed_limit=100.0, accel_limit=1.0e4),
    "T_s": 1e-3,
}


def _same_motor(a: Motor, b: Motor) -> bool:
    return a.describe() == b.describe() and all(
        np.array_equal(getattr(a, m), getattr(b, m)) for m in ("A", "B", "C")
    )


@pytest.mark.parametrize("name, old", [("prototype", OLD_PROTOTYPE), ("ideal", OLD_IDEAL)])
def test_presets_equal_the_previous_definitions(name, old):
    s = preset(name)
    assert s.sensing.sensors() == old["sensors"]
    assert _same_motor(s.motor.motor(), old["motor"])
    assert s.timing.T_s == old["T_s"]
    # every former copy now reads the one definition
    from cobot_design.experiments.setup import SENSING, sensing_preset
    from cobot_design.tuning.scenarios import (
        MOTOR_ACCEL_LIMIT,
        MOTOR_SPEED_LIMIT,
        T_S,
        Scenario,
    )

    assert SENSING == tuple(PRESETS)
    theirs = sensing_preset(name)
    assert theirs["sensors"] == old["sensors"] and theirs["T_s"] == old["T_s"]
    assert _same_motor(theirs["motor"], old["motor"])
    sc = Scenario("s", "circle", sensing=name)
    assert sc.sensors() == old["sensors"]
    assert sc.run_settings().sensing == s.sensing and sc.run_settings().motor == s.motor
    assert (T_S, MOTOR_SPEED_LIMIT, MOTOR_ACCEL_LIMIT) == (1e-3, 100.0, 1.0e4)


def test_prototype_sensing_of_deploy_and_cli_is_the_preset():
    from cobot_design.cli import _names, build_parser
    from cobot_design.deploy.controller_c import (
        DEFAULT_MOTOR_SPEED_LIMIT,
        DEFAULT_T_S,
        default_sensors,
    )

    assert default_sensors() == OLD_PROTOTYPE["sensors"] == preset("prototype").sensing.sensors()
    assert DEFAULT_T_S == 1e-3 and DEFAULT_MOTOR_SPEED_LIMIT == 100.0
    assert (_names.PROTOTYPE_COUNTS_PER_REV, _names.PROTOTYPE_CUTOFF_HZ) == (16384, 30.0)
    parser = build_parser()
    sim = parser.parse_args(["simulate", "--sensors", "encoder"])
    assert Sensors.encoder(sim.counts, sim.filter_hz) == OLD_PROTOTYPE["sensors"]
    exp = parser.parse_args(["export-c", "--controller", "velocity-ratio"])
    assert Sensors.encoder(exp.counts_per_rev, exp.cutoff_hz) == OLD_PROTOTYPE["sensors"]


def _assert_same_run(a: SimulationResult, b: SimulationResult) -> None:
    for k in ARRAY_FIELDS:
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.status == b.status and a.message == b.message
    assert json.dumps(a.metrics, sort_keys=True) == json.dumps(b.metrics, sort_keys=True)
    skip = {"wall_time_s", "build_time_s"}
    assert {k: v for k, v in a.metadata.items() if k not in skip} == {
        k: v for k, v in b.metadata.items() if k not in skip
    }


@pytest.mark.parametrize(
    "extra",
    [
        {},
        {"reference": "path", "human": "pusher", "substeps": 2, "start": "path"},
    ],
)
def test_simulate_with_settings_equals_simulate_with_the_keywords(extra):
    kwargs = dict(OLD_PROTOTYPE, t_f=0.4, max_joint_speed=40.0, end_tol=4e-3, log_every=2, **extra)
    human = kwargs.pop("human", "leader")
    by_kwargs = simulate("ellipse", "velocity-ratio", human, **kwargs)
    settings = preset("prototype").with_(
        t_f=0.4, max_joint_speed=40.0, end_tol=4e-3, log_every=2, **extra
    )
    by_settings = simulate("ellipse", "velocity-ratio", settings=settings)
    _assert_same_run(by_kwargs, by_settings)
    assert by_kwargs.t.size == 201  # 401 samples decimated by 2: the settings' log_every


def test_keywords_override_the_settings():
    r = simulate("circle", "hold-ratio", settings="prototype", t_f=0.2, T_s=2e-3)
    s = settings_of(r)
    assert s.timing == TimingSettings(2e-3, 0.2, 1)
    assert s.sensing == preset("prototype").sensing
    assert r.metadata["T_s"] == 2e-3 and r.metadata["sensors"]["counts_per_rev"] == 16384


def test_batch_and_rollout_take_settings():
    settings = preset("prototype", t_f=0.05)
    a = simulate_batch(
        "circle", "velocity-ratio", gains=[None, None], workers=1, settings=settings
    )
    b = simulate_batch(
        "circle",
        "velocity-ratio",
        "leader",
        gains=[None, None],
        workers=1,
        t_f=0.05,
        **OLD_PROTOTYPE,
    )
    for x, y in zip(a, b, strict=True):
        _assert_same_run(x, y)
    f1, rows = rollout_function("circle", "velocity-ratio", settings=settings)
    f2, _ = rollout_function("circle", "velocity-ratio", "leader", t_f=0.05, **OLD_PROTOTYPE)
    g = a[0].metadata["gains"]
    y1, z1 = f1(g)
    y2, z2 = f2(g)
    assert np.array_equal(np.asarray(y1), np.asarray(y2))
    assert np.array_equal(np.asarray(z1), np.asarray(z2))
    # and the rollout is the simulated run (the VM and the compiled loop agree closely)
    q = np.asarray(y1)[rows["q"]].T
    assert np.allclose(q, a[0].q, atol=1e-9)


def test_prepare_records_its_settings():
    prep = prepare("circle", "hold-ratio", settings="prototype", t_f=0.1, elbow=1)
    assert prep.run_settings == preset("prototype").with_(t_f=0.1, elbow=1)
    assert prep.sensors == OLD_PROTOTYPE["sensors"]


SAMPLES = [
    RunSettings(),
    preset("prototype"),
    preset(
        "prototype",
        t_f=2.5,
        T_s=5e-4,
        substeps=3,
        reference="path",
        elbow=-1,
        through_boundary="keep",
        start="paper",
        max_joint_speed=20.0,
        end_tol=1e-3,
        log_every=10,
        progress=True,
        backend="vm",
        human=get_human("noisy-pusher", seed=7, bias=(0.1, -0.2)),
    ),
    RunSettings(motor=MotorSettings(0.02, math.inf, 5e3)),
    RunSettings(
        motor=MotorSettings.from_motor(
            Motor(control.tf([400.0], [1.0, 28.0, 400.0]), speed_limit=80.0)
        )
    ),
    RunSettings(
        sensing=SensingSettings.from_sensors(
            Sensors(4096, "difference", control.tf([1.0], [1e-4, 2e-2, 1.0]))
        )
    ),
    RunSettings(sensing=SensingSettings(2000, "difference")),
]


@pytest.mark.parametrize("s", SAMPLES)
def test_toml_and_dict_round_trips_are_exact(s, tmp_path):
    assert RunSettings.from_toml(s.to_toml()) == s
    assert RunSettings.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    path = save_settings(s, tmp_path / "run.toml")
    assert load_settings(path) == s


def test_settings_from_objects_run_the_same_models():
    motor = Motor(control.tf([400.0], [1.0, 28.0, 400.0]), speed_limit=80.0)
    m = MotorSettings.from_motor(motor).motor()
    assert m.describe() == motor.describe()
    assert MotorSettings.from_motor(Motor()) == MotorSettings()
    sens = Sensors(4096, "difference", control.tf([1.0], [1e-4, 2e-2, 1.0]))
    rebuilt = SensingSettings.from_sensors(sens).sensors()
    for a, b in zip(rebuilt.discrete_filter(1e-3), sens.discrete_filter(1e-3), strict=True):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_a_toml_file_may_start_from_a_preset(tmp_path):
    (tmp_path / "s.toml").write_text('preset = "prototype"\n[timing]\nt_f = 3\n')
    s = load_settings(tmp_path / "s.toml")
    assert s == preset("prototype", t_f=3.0) and isinstance(s.timing.t_f, float)
    (tmp_path / "h.toml").write_text('[human]\nname = "pusher"\nseed = 4\n')
    assert load_settings(tmp_path / "h.toml").human == get_human("pusher", seed=4)


@pytest.mark.parametrize(
    "text, match",
    [
        ("colour = 1\n", r"s.toml: unknown key 'colour'; known keys"),
        ("[timing]\nTs = 1e-3\n", r"s.toml: unknown key 'Ts' in \[timing\] \(value 0.001\)"),
        (
            '[timing]\nT_s = "fast"\n',
            r"s.toml: \[timing\] T_s must be positive and finite, "
            r"got 'fast'",
        ),
        ("[timing]\nsubsteps = 1.5\n", r"\[timing\] substeps must be a positive integer, got 1.5"),
        # 10**6 substeps on a 0.5 s run ran past 200 s
        (
            "[timing]\nsubsteps = 1000000\n",
            r"\[timing\] substeps must be at most 1000, got 1000000",
        ),
        ("timing = 3\n", r"\[timing\] must be a table, got 3"),
        (
            '[sensing]\ncounts_per_rev = "many"\n',
            r"\[sensing\] counts_per_rev must be a "
            r"positive integer, got 'many'",
        ),
        (
            '[reference]\nmode = "space"\n',
            r"\[reference\] reference must be 'time' or 'path', "
            r"got 'space'",
        ),
        ("[reference]\nelbow = 2\n", r"\[reference\] elbow must be 1 or -1, got 2"),
        ("[logging]\nprogress = 1\n", r"\[logging\] progress must be true or false, got 1"),
        ('[human]\nstiffness = "soft"\n', r"\[human\] human stiffness must be a real number"),
        ("[human]\nmood = 1\n", r"unknown key 'mood' in \[human\]"),
        ("[motor]\nservo_num = [1.0]\n", r"\[motor\] servo_num and servo_den must be given"),
        (  # was accepted and ran with exact velocities, the cut-off silently unused
            "[sensing]\ncounts_per_rev = 2000\ncutoff_hz = 5.0\n",
            r"\[sensing\] cutoff_hz = 5.0 has no effect with velocity = 'ideal'",
        ),
        (
            "[sensing]\nfilter_num = [1.0]\nfilter_den = [1.0, 1.0]\n",
            r"\[sensing\] filter_num = \(1.0,\) has no effect with velocity = 'ideal'",
        ),
        ('backend = "gpu"\n', r"s.toml: backend must be 'auto', 'compiled' or 'vm', got 'gpu'"),
        ('preset = "lab"\n', r"preset must be one of \['prototype', 'ideal'\], got 'lab'"),
        ("[timing\n", r"s.toml: not valid TOML"),
        # were a RecursionError (exit 1) and an unnamed int-digit-limit message
        ("a = " + "[" * 5000 + "]" * 5000 + "\n", r"s.toml: not valid TOML: nested too deeply"),
        ("[timing]\nt_f = " + "9" * 5000 + "\n", r"s.toml: not valid TOML: Exceeds the limit"),
    ],
)
def test_bad_settings_files_name_the_key(tmp_path, text, match):
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(ValueError, match=match):
        load_settings(tmp_path / "s.toml")


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: TimingSettings(T_s=0.0), r"^T_s must be positive and finite, got 0.0$"),
        (lambda: TimingSettings(t_f=math.nan), "t_f must be positive and finite, got nan"),
        (lambda: TimingSettings(substeps=True), "substeps must be a positive integer, got True"),
        (lambda: SensingSettings(counts_per_rev=0), "counts_per_rev must be a positive integer"),
        (lambda: SensingSettings(velocity="exact"), "velocity must be 'ideal' or 'difference'"),
        (lambda: SensingSettings(cutoff_hz=-1.0), "cut-off frequency"),
        (
            lambda: SensingSettings(cutoff_hz=5.0, filter_num=(1.0,), filter_den=(1.0, 1.0)),
            "not both",
        ),
        (
            lambda: SensingSettings(
                velocity="difference", filter_num=(2.0,), filter_den=(1.0, 1.0)
            ),
            "unit static gain",
        ),
        (lambda: MotorSettings(speed_limit=0.0), "speed_limit must be positive, got 0.0"),
        (lambda: MotorSettings(time_constant=-0.01), "time_constant must be positive"),
        (lambda: MotorSettings(servo_num=(1.0,), servo_den=(1.0, -1.0)), "servo must be stable"),
        (lambda: ReferenceSettings(through_boundary="jump"), "through_boundary must be 'flip'"),
        (lambda: ReferenceSettings(start="home"), "start must be 'auto', 'paper' or 'path'"),
        (lambda: LimitSettings(end_tol=math.inf), "end_tol must be positive"),
        (lambda: LoggingSettings(log_every=0), "log_every must be a positive integer, got 0"),
        (lambda: RunSettings(timing=1e-3), "timing must be a TimingSettings, got 0.001"),
        (lambda: RunSettings(backend="gpu"), "backend must be 'auto', 'compiled' or 'vm'"),
        (lambda: RunSettings().with_(Ts=1e-3), r"unknown run setting 'Ts'; known:"),
        (lambda: RunSettings().with_(sensors="encoder"), "sensors must be a Sensors, got"),
        (lambda: preset("lab"), r"settings preset must be one of \['prototype', 'ideal'\]"),
        (lambda: simulate(settings=3), "settings must be a RunSettings or a preset name, got 3"),
    ],
)
def test_invalid_settings_are_value_errors_naming_the_field(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_settings_are_frozen_and_derived_by_replace():
    s = preset("prototype")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.backend = "vm"  # type: ignore[misc]
    t = dataclasses.replace(s, timing=dataclasses.replace(s.timing, T_s=2e-3))
    assert t == s.with_(T_s=2e-3) and s.timing.T_s == 1e-3
    assert s.with_(T_s=None) == s  # None: unchanged
    # a whole group and a single field of it: the field applies on top, in either order
    for kw in (
        {"timing": TimingSettings(t_f=2.0), "T_s": 2e-3},
        {"T_s": 2e-3, "timing": TimingSettings(t_f=2.0)},
    ):
        assert s.with_(**kw).timing == TimingSettings(2e-3, 2.0, 1)


def test_a_saved_result_records_its_settings_and_an_old_one_still_loads(tmp_path):
    settings = preset(
        "prototype", t_f=0.3, human=get_human("noisy-leader", seed=5), log_every=3, backend="vm"
    )
    r = simulate("circle", "velocity-ratio", settings=settings)
    r.save(tmp_path / "new")
    new = SimulationResult.load(tmp_path / "new")
    assert settings_of(new) == settings == settings_of(r)
    # a result saved before settings were recorded: the same metadata without them
    old_md = {k: v for k, v in r.metadata.items() if k != "run_settings"}
    old = SimulationResult(
        **{k: getattr(r, k) for k in ARRAY_FIELDS},
        status=r.status,
        message=r.message,
        t_diverged=r.t_diverged,
        metrics=r.metrics,
        metadata=old_md,
    )
    old.save(tmp_path / "old")
    loaded = SimulationResult.load(tmp_path / "old")
    assert "run_settings" not in loaded.metadata
    for k in ARRAY_FIELDS:
        assert np.array_equal(getattr(loaded, k), getattr(r, k))
    # reconstructed from what it does hold: the elbow branch is the resolved one
    assert settings_of(loaded) == settings.with_(elbow=r.metadata["elbow"])
    again = simulate("circle", "velocity-ratio", settings=settings_of(loaded))
    assert np.array_equal(again.q, r.q)


def test_settings_of_refuses_what_is_not_a_result():
    with pytest.raises(ValueError, match="result must be a SimulationResult"):
        settings_of(object())


def test_a_committed_result_saved_before_settings_gives_its_settings():
    """tests/simulation/data/saved_before_status_names: written by an earlier version."""
    import os

    old = os.path.join(os.path.dirname(__file__), "data", "saved_before_status_names")
    with pytest.warns(RenamedWarning, match="'completion_tol' -> 'end_tol'"):
        back = SimulationResult.load(old)
    assert "run_settings" not in back.metadata
    s = settings_of(back)
    assert s == preset("ideal", t_f=0.05, backend="vm", elbow=back.metadata["elbow"])
    why = version_mismatch("casadi")
    if why:  # the file's numbers are those of the CasADi it was written with
        pytest.skip(f"{why}: equality to round-off needs the CasADi the file was saved with")
    again = simulate("circle", "velocity-ratio", settings=s)
    for name in ARRAY_FIELDS:
        np.testing.assert_allclose(
            getattr(again, name), getattr(back, name), rtol=1e-9, atol=1e-15, err_msg=name
        )


def test_a_settings_file_with_the_old_end_tolerance_name_reads_with_a_warning(tmp_path):
    # issue 23: "completion_tol" was the end tolerance, not the task; now end_tol
    f = tmp_path / "old.toml"
    f.write_text("[limits]\ncompletion_tol = 0.004\n")
    with pytest.warns(RenamedWarning) as seen:
        s = load_settings(f)
    assert len(seen) == 1
    assert str(seen[0].message) == (
        f"{f} [limits]: 'completion_tol' is the old name of 'end_tol'; read as 'end_tol' "
        "(rename it)"
    )
    assert s.limits.end_tol == 0.004 and s == preset("ideal", end_tol=0.004)
    f.write_text("[limits]\ncompletion_tol = 0.004\nend_tol = 0.003\n")
    with pytest.raises(ValueError, match=r"\[limits\]: 'completion_tol' is the old name of "):
        load_settings(f)
    with pytest.raises(TypeError, match="completion_tol"):  # the keyword is gone from the API
        simulate("circle", t_f=0.1, completion_tol=0.004)


@pytest.mark.parametrize("name", ["", 5, None])
def test_register_sensing_refuses_a_name_that_is_not_a_non_empty_string(name):
    from cobot_design.simulation.settings import SENSING_PRESETS, register_sensing

    before = dict(SENSING_PRESETS)
    with pytest.raises(ValueError, match=r"sensing preset name must be a non-empty string, got "):
        register_sensing(name, SensingSettings())
    assert SENSING_PRESETS == before


def test_an_unknown_run_setting_lists_each_known_name_once():
    # 'human', 'motor' and 'reference' were listed twice (a flat name and a group)
    with pytest.raises(ValueError, match=r"unknown run setting 'seed'; known: ") as info:
        RunSettings().with_(seed=3)  # as export_plant_fmu(..., seed=3) passes it on
    listed = str(info.value).split("known: ", 1)[1]
    names = [n.strip(" '[]") for n in listed.split(",")]
    assert len(names) == len(set(names)) and {"human", "motor", "t_f"} <= set(names), names


def test_a_mistyped_human_name_is_refused_and_a_saved_custom_one_still_loads(tmp_path):
    # [human] name = "pushr" ran the preset's leader under the name "pushr"
    from cobot_design.simulation.human import get_human

    typo = tmp_path / "typo.toml"
    typo.write_text('[human]\nname = "pushr"\n')
    with pytest.raises(
        ValueError,
        match=r"\[human\] name 'pushr' is no registered model .*"
        r"missing: \['pace', ",
    ):
        load_settings(typo)
    mine = dataclasses.replace(get_human("pusher", push_force=0.8), name="my-pusher")
    s = RunSettings(human=mine)
    assert load_settings(save_settings(s, tmp_path / "mine.toml")) == s  # every field given
