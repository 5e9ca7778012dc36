"""SimulationResult files: one save, one run; anything else is a ValueError naming the file."""

import json
import os
import shutil

import numpy as np
import pytest

from cobot_design import _pairs
from cobot_design.simulation import simulate
from cobot_design.simulation.result import ARRAY_FIELDS, SimulationResult, check_result_files
from cobot_design.simulation.vocabulary import RenamedWarning
from tools.generate_c import version_mismatch


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """Two short runs saved side by side: ``a`` (t_f = 0.05 s) and ``b`` (t_f = 0.1 s)."""
    d = tmp_path_factory.mktemp("results")
    a = simulate("circle", "velocity-ratio", "leader", t_f=0.05, backend="vm")
    b = simulate("circle", "velocity-ratio", "leader", t_f=0.1, backend="vm")
    a.save(d / "a")
    b.save(d / "b")
    return d, a, b


def _copy(saved, tmp_path, name="a"):
    d = saved[0]
    for ext in (".npz", ".json"):
        shutil.copy(d / f"{name}{ext}", tmp_path / f"r{ext}")
    return tmp_path / "r.npz", tmp_path / "r.json"


def _edit(js, edit):
    meta = json.loads(js.read_text())
    edit(meta)
    meta["checksum"] = _pairs._checksum(meta)  # consistent, as a careful hand edit would be
    js.write_text(json.dumps(meta))


def test_round_trip_is_exact(saved, tmp_path):
    npz, js = _copy(saved, tmp_path)
    back = SimulationResult.load(npz)
    a = saved[1]
    assert back.status == a.status and back.metrics == a.metrics
    assert back.metadata == json.loads(json.dumps(a.metadata))
    for name in ARRAY_FIELDS:
        assert np.array_equal(getattr(back, name), getattr(a, name)), name


def test_arrays_of_one_run_with_metadata_of_another_are_refused(saved, tmp_path):
    """Issue 9 item 3: a crash between the writes left t_f = 1 s metadata on 2 s arrays."""
    npz, js = _copy(saved, tmp_path, "a")
    shutil.copy(saved[0] / "b.npz", npz)
    with pytest.raises(ValueError, match="are not one saved result") as info:
        SimulationResult.load(npz)
    assert str(npz) in str(info.value) and str(js) in str(info.value)


def test_interrupted_save_leaves_a_detectable_mismatch(saved, tmp_path, monkeypatch):
    npz, js = _copy(saved, tmp_path, "a")
    real_replace, calls = os.replace, []

    def die_after_first(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(_pairs.os, "replace", die_after_first)
    with pytest.raises(KeyboardInterrupt):
        saved[2].save(tmp_path / "r")
    monkeypatch.undo()
    with pytest.raises(ValueError, match="not one saved result"):
        SimulationResult.load(npz)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: m.update(status="nonsense"), r"status must be one of .*got 'nonsense'"),
        (lambda m: m.update(status="diverged"), "t_diverged of a diverged run must be a finite"),
        (lambda m: m.update(status="saturated"), "status 'saturated' but no motor limit"),
        (lambda m: m.update(status="diverged", t_diverged=0.02), "t_diverged = 0.02 s but"),
        (lambda m: m.update(t_diverged=0.01), "t_diverged must be null .* status 'ok'"),
        (lambda m: m.update(message=5), "message must be a string"),
        (lambda m: m.update(metrics=[1]), "metrics must be an object"),
        (lambda m: m["metadata"].update(t_f=1.0), r"arrays hold 51 samples, metadata t_f = 1.0"),
        (lambda m: m["metadata"].update(T_s=2e-3), "arrays hold 51 samples"),
        (
            lambda m: m["metadata"]["params"]["values"].update(L3=0.1),
            "metadata params describe 3 links, arrays have 2",
        ),
        (lambda m: m.update(format="cobot_design.SimulationResult/1"), "format .* is not"),
    ],
)
def test_metadata_that_does_not_describe_the_arrays_is_refused(saved, tmp_path, edit, match):
    npz, js = _copy(saved, tmp_path)
    _edit(js, edit)
    with pytest.raises(ValueError, match=match) as info:
        SimulationResult.load(npz)
    assert str(js) in str(info.value)


def _arrays(a):
    return {k: np.array(getattr(a, k)) for k in ARRAY_FIELDS}


def _meta(a):
    return json.loads(
        json.dumps(
            {
                "status": a.status,
                "message": a.message,
                "t_diverged": None,
                "metrics": a.metrics,
                "metadata": a.metadata,
            }
        )
    )


def test_check_result_files_refuses_arrays_that_are_not_one_run(saved):
    a = saved[1]
    check_result_files(_meta(a), _arrays(a))  # the real one passes
    cases = [
        ("q", lambda x: x[:-1], r"array 'q' has shape \(50, 2\): axis 0 must be n = 51"),
        ("w_s", lambda x: np.zeros((x.shape[0], 2)), r"'w_s_cmd' .* axis 1 must be G = 2"),
        ("X", lambda x: x[:, :1], r"array 'X' has shape \(51, 1\): axis 1 must be 2"),
        (
            "dq",
            lambda x: np.where(np.arange(x.shape[0])[:, None] == 7, np.nan, x),
            "array 'dq' must be finite",
        ),
        ("energy", lambda x: np.full_like(x, np.inf), "array 'energy' must be finite"),
        ("t", lambda x: x[::-1].copy(), "array 't' must be strictly increasing"),
        ("t", lambda x: x * 1.5, "array 't' is not k"),
        ("speed_saturated", lambda x: x.astype(float), "array 'speed_saturated' must have kind"),
        ("det_J", lambda x: x.astype(complex), "array 'det_J' must have kind 'iuf'"),
    ]
    for name, change, match in cases:
        arrays = _arrays(a)
        arrays[name] = change(arrays[name])
        with pytest.raises(ValueError, match=match):
            check_result_files(_meta(a), arrays)
    arrays = _arrays(a)
    for k in ("w_s", "w_s_cmd", "w_s_applied", "lam", "gear_residual"):
        arrays[k] = np.zeros((arrays[k].shape[0], 2))
    with pytest.raises(ValueError, match="2 joints need 1 gear columns, got 2"):
        check_result_files(_meta(a), arrays)
    arrays = _arrays(a)
    del arrays["lam"]
    with pytest.raises(ValueError, match=r"missing \['lam'\]"):
        check_result_files(_meta(a), arrays)


def test_string_arrays_are_refused(saved, tmp_path):
    npz, js = _copy(saved, tmp_path)
    run_id = json.loads(js.read_text())["run_id"]
    arrays = _arrays(saved[1])
    arrays["t"] = np.array([str(v) for v in arrays["t"]])
    import zipfile

    with zipfile.ZipFile(npz, "w") as zf:
        for k, v in arrays.items():
            with zf.open(k + ".npy", "w") as fh:
                np.lib.format.write_array(fh, v)
        zf.comment = f"cobot_design run_id={run_id}".encode()
    with pytest.raises(ValueError, match=r"'t.npy' holds shape \(51,\) <U"):
        SimulationResult.load(npz)


DATA = os.path.join(os.path.dirname(__file__), "data")


def test_result_saved_with_the_old_status_names_loads_and_equals_a_new_run():
    """A file written before the status/task split (status "completed", metric
    "completed") loads with the new names and equals the same run simulated now."""
    old = os.path.join(DATA, "saved_before_status_names")
    with open(old + ".json", encoding="utf-8") as fh:
        raw = json.load(fh)
    assert raw["status"] == "completed" and "completed" in raw["metrics"]  # the old names
    assert "completion_tol" in raw["metadata"]
    with pytest.warns(RenamedWarning) as seen:
        back = SimulationResult.load(old)
    assert len(seen) == 1  # one line per file, naming every old name and its new one
    message = str(seen[0].message)
    assert message.startswith(f"{old}.json: old names read as the new ones: ")
    for pair in (
        "status 'completed' -> 'ok'",
        "'completed' -> 'end_reached'",
        "'completion_tol' -> 'end_tol'",
    ):
        assert pair in message
    assert back.metadata["end_tol"] == 5e-3 and "completion_tol" not in back.metadata
    new = simulate("circle", "velocity-ratio", "leader", t_f=0.05, backend="vm", settings="ideal")
    assert back.status == new.status == "ok"
    assert set(back.metrics) == set(new.metrics) and "completed" not in back.metrics
    assert back.metrics["end_reached"] is new.metrics["end_reached"] is False
    assert back.task_completed() == new.task_completed() is False
    why = version_mismatch("casadi")
    if why:  # the file's numbers are those of the CasADi it was written with
        pytest.skip(f"{why}: equality to round-off needs the CasADi the file was saved with")
    for k, v in new.metrics.items():
        assert back.metrics[k] == (
            pytest.approx(v, rel=1e-9, abs=1e-15) if isinstance(v, float) else v
        ), k
    for name in ARRAY_FIELDS:
        np.testing.assert_allclose(
            getattr(back, name), getattr(new, name), rtol=1e-9, atol=1e-15, err_msg=name
        )


def test_upgrade_keeps_current_names_and_maps_only_the_old_ones():
    from cobot_design.simulation.result import upgrade_saved_names

    current = {"status": "saturated", "metrics": {"end_reached": True, "status": "saturated"}}
    assert upgrade_saved_names(current) == current  # silently (warnings are errors here)
    old = {
        "status": "completed",
        "metrics": {"completed": True, "completion_time_s": 2.0, "status": "completed"},
        "metadata": {"completion_tol": 4e-3, "run_settings": {"limits": {"completion_tol": 4e-3}}},
    }
    with pytest.warns(RenamedWarning, match=r"^x\.json: .*'completion_time_s' -> 'end_reach"):
        assert upgrade_saved_names(old, "x.json") == {
            "status": "ok",
            "metrics": {"end_reached": True, "end_reached_time_s": 2.0, "status": "ok"},
            "metadata": {"end_tol": 4e-3, "run_settings": {"limits": {"end_tol": 4e-3}}},
        }
    assert old["status"] == "completed"  # the input is not modified


def test_task_and_status_are_different_words():
    """Status "ok" with 80 mm of path error is not a completed task; a saturated run
    that stayed on the path is (issue 11: "task completed: True" at 80 mm)."""
    from cobot_design.simulation.result import STATUSES, task_completed

    assert "completed" not in STATUSES
    far = {"end_reached": True, "max_path_error_mm": 80.0}
    assert not task_completed(far, "ok")
    assert task_completed({**far, "max_path_error_mm": 20.0}, "saturated")
    assert not task_completed({**far, "max_path_error_mm": 1.0}, "diverged")
    assert not task_completed({"end_reached": False, "max_path_error_mm": 1.0}, "ok")
    assert not task_completed({"end_reached": True, "max_path_error_mm": None}, "ok")


def test_summary_line_uses_the_task_definition(saved):
    a = saved[1]
    far = SimulationResult(
        **{n: getattr(a, n) for n in ARRAY_FIELDS},
        status="ok",
        metrics={**a.metrics, "end_reached": True, "max_path_error_mm": 80.0},
    )
    text = far.summary()
    assert ": ok" in text.splitlines()[0]
    assert "task completed: no (end reached: yes, max path error <= 20 mm: no)" in text
    near = SimulationResult(
        **{n: getattr(a, n) for n in ARRAY_FIELDS},
        status="ok",
        metrics={**a.metrics, "end_reached": True, "max_path_error_mm": 3.0},
    )
    assert "task completed: yes" in near.summary()


def test_run_status_is_decided_in_one_place():
    from cobot_design.simulation.result import run_status

    kw = {
        "n_samples": 1500,
        "T_s": 1e-3,
        "first_limited": {"speed": 0.2, "accel": 0.3},
        "speed_limit": 100.0,
        "accel_limit": 1e4,
    }
    assert run_status(None, {"speed_saturated_fraction": 0.0}, **kw) == ("ok", None, "")
    status, t_div, msg = run_status(
        None, {"speed_saturated_fraction": 0.5, "accel_limited_fraction": 0.0}, **kw
    )
    assert (status, t_div) == ("saturated", None)
    assert msg == "speed limit 100 rad/s from t = 0.2000 s (50.00% of samples)"
    status, t_div, msg = run_status("non-finite state", {"speed_saturated_fraction": 1}, **kw)
    assert (status, t_div) == ("diverged", 1.5) and msg.endswith("non-finite state")


def test_repr_and_saved_json_say_whether_the_task_was_done(tmp_path):
    # issue 23: the repr printed the arrays; the .json held no word about the task
    held = simulate("circle", "hold-ratio", t_f=0.2, backend="vm")
    assert repr(held) == (
        "<SimulationResult hold-ratio on circle: ok, task NOT completed, 201 samples to t = 0.2 s>"
    )
    _, js = held.save(tmp_path / "held")
    assert json.loads(js.read_text())["task_completed"] is False
    assert SimulationResult.load(tmp_path / "held").task_completed() is False
