"""The reproduction, shortened (12 s runs): the issue's thresholds and the documented findings.

The full-length run is executed by notebooks/03_reproduce_paper.ipynb (and by
`cobot-design reproduce`), whose numbers are in README.md.
"""

import json

import numpy as np
import pytest

from cobot_design.experiments import reproduce, reproduction_controllers, write_reproduction
from cobot_design.experiments.setup import CONTROLLER_NAMES


@pytest.fixture(scope="module")
def rep():
    return reproduce(fast=True, robustness=False)


@pytest.fixture(scope="module")
def summary(rep):
    return rep.summary()


def test_json_shape_and_fields(summary, rep, tmp_path):
    files = write_reproduction(rep, tmp_path)
    data = json.loads(files["json"].read_text())
    assert set(data) == {"circle", "ellipse"}
    for exp in data:
        assert {"classical", "velocity-ratio"} <= set(data[exp])
        for entry in data[exp].values():
            for key in (
                "rms_path_error_mm",
                "max_path_error_mm",
                "peak_motor_speed_rad_s",
                "task_completed",
                "end_reached",
                "min_abs_det_J",
                "status",
            ):
                assert key in entry
            assert isinstance(entry["task_completed"], bool)
            assert "completed" not in entry  # one word per meaning (issue 11)
            assert entry["status"] in ("ok", "saturated", "diverged")
    assert (tmp_path / "report.md").read_text().startswith("# Reproduction")
    assert sum(p.suffix == ".png" for p in files.values()) == 10
    assert data == summary


def test_circle_velocity_ratio_meets_threshold(summary):
    e = summary["circle"]["velocity-ratio"]
    assert e["task_completed"] and e["status"] == "ok"
    assert e["rms_path_error_mm"] <= 5.0


def test_ellipse_velocity_ratio_meets_threshold(summary):
    e = summary["ellipse"]["velocity-ratio"]
    assert e["task_completed"] and e["status"] == "ok"
    assert e["rms_path_error_mm"] <= 10.0
    assert e["peak_motor_speed_rad_s"] <= 0.1 * 100.0  # well inside the 100 rad/s limit
    assert e["min_abs_det_J"] < 1e-4  # it did pass the stretched pose (t = 10 s < 12 s)


def test_circle_well_posed_controllers_complete_with_same_motor_magnitude(summary):
    """The paper's Fig. 7 claim holds for the well-posed Cartesian baseline."""
    c = summary["circle"]
    for name in ("velocity-ratio", "velocity-ratio-no-omega", "cartesian", "cartesian-dls"):
        assert c[name]["task_completed"], name
    ratio = (
        c["cartesian"]["peak_motor_speed_rad_s"] / c["velocity-ratio"]["peak_motor_speed_rad_s"]
    )
    assert 0.5 < ratio < 2.0


def test_documented_non_reproduction_classical_as_printed(summary):
    """Eqs. 2-3 as printed saturate the motor even on the circle (README, 'Reproduction').

    If this starts failing, the classical controller has changed behaviour: update the
    README's findings, not this test's expectation.
    """
    e = summary["circle"]["classical"]
    assert e["status"] == "saturated"
    assert e["peak_motor_command_rad_s"] >= 99.0  # the command hits the 100 rad/s limit
    assert not e["task_completed"]
    assert e["rms_path_error_mm"] > 10 * summary["circle"]["velocity-ratio"]["rms_path_error_mm"]


def test_cartesian_inverse_peaks_at_the_singularity(summary):
    """J^-1 drives the motor far harder on the ellipse (singular pose) than on the circle."""
    circle = summary["circle"]["cartesian"]["peak_motor_speed_rad_s"]
    ellipse = summary["ellipse"]["cartesian"]["peak_motor_speed_rad_s"]
    vr = summary["ellipse"]["velocity-ratio"]["peak_motor_speed_rad_s"]
    assert ellipse > 5 * circle
    assert ellipse > 5 * vr


def test_every_controller_runs_and_reports(summary):
    for exp in ("circle", "ellipse"):
        labels = set(summary[exp])
        assert set(CONTROLLER_NAMES) <= labels
        for entry in summary[exp].values():
            assert entry["status"] in ("ok", "saturated", "diverged")
            assert np.isfinite(entry["rms_path_error_mm"]) or entry["status"] == "diverged"


def test_paper_gain_variants_present():
    labels = [s.label for s in reproduction_controllers("ellipse")]
    assert "velocity-ratio-paper-gains" in labels and "classical-paper-gains" in labels
    with pytest.raises(ValueError, match="experiment must be one of"):
        reproduction_controllers("square")


def test_given_gains_replace_the_retuned_ones_of_that_controller_only():
    from cobot_design.experiments import RETUNED_GAINS

    specs = {
        s.label: s
        for s in reproduction_controllers(
            "circle", gains={"velocity-ratio": {"K11": 2.5}, "cartesian": {"k_R": 7.0}}
        )
    }
    vr = specs["velocity-ratio"]
    assert vr.gain_source == "gains-file"
    np.testing.assert_array_equal(vr.gains, [2.5, *RETUNED_GAINS["circle"]["velocity-ratio"][1:]])
    assert specs["cartesian"].gains.tolist() == [7.0]
    assert specs["classical"].gain_source == "retuned"
    assert specs["velocity-ratio-paper-gains"].gain_source == "paper"
    with pytest.raises(ValueError, match="unknown controller 'hold-ratio'"):
        reproduction_controllers("circle", gains={"hold-ratio": {}})
    with pytest.raises(ValueError, match="unknown gain 'k_R'"):
        reproduction_controllers("circle", gains={"velocity-ratio": {"k_R": 1.0}})


def test_bad_arguments():
    with pytest.raises(ValueError, match="experiment must be one of"):
        reproduce(["square"], robustness=False)
    with pytest.raises(ValueError, match="seeds must be >= 1"):
        reproduce(seeds=0)


def test_robustness_rows_small(tmp_path):
    rep = reproduce(
        ["circle"], fast=True, seeds=1, encoders=(2000,), humans=(("noisy-pusher", "path"),)
    )
    rows = rep.robustness
    assert len(rows) == len(CONTROLLER_NAMES)
    for row in rows:
        assert row["encoder_counts_per_rev"] == 2000 and row["reference"] == "path"
        assert 0.0 <= row["task_completed_rate"] <= 1.0
    files = write_reproduction(rep, tmp_path)  # the study ran: its file is written
    assert json.loads(files["robustness"].read_text())["robustness"] == json.loads(
        json.dumps(rows, default=str)
    )


@pytest.fixture(scope="module")
def full_ellipse():
    return reproduce(["ellipse"], robustness=False).summary()["ellipse"]


def test_completed_means_the_path_was_followed_not_only_its_end_reached(full_ellipse):
    """The leader drags the end effector to X_d(t_f) whatever the controller does, so
    reaching the end point alone would call a 580 mm excursion "completed" (the paper's
    ellipse claim is that the classical controller does *not* achieve the task)."""
    from cobot_design.simulation.vocabulary import TASK_MAX_PATH_ERROR_MM

    e = full_ellipse["classical-paper-gains"]
    assert e["end_reached"] and e["max_path_error_mm"] > 100.0
    assert not e["task_completed"]
    for label, entry in full_ellipse.items():
        on_path = entry["max_path_error_mm"] <= TASK_MAX_PATH_ERROR_MM
        assert entry["task_completed"] == (entry["end_reached"] and on_path), label
    assert full_ellipse["velocity-ratio"]["task_completed"]


def test_findings_give_verdicts_on_the_papers_claims(rep, summary):
    """The Findings section says, with numbers, which claims reproduce and which do not."""
    from cobot_design.experiments.reproduce import report_markdown

    text = report_markdown(rep)
    findings = text.split("## Findings")[1].split("\n## ")[0]
    c = summary["circle"]
    # Eqs. 2-3 as printed saturate on the circle: Fig. 7's "same magnitude" fails
    assert "Fig. 7" in findings and "does not reproduce" in findings
    assert f"{c['classical']['peak_motor_speed_rad_s']:.2f} rad/s" in findings
    # the thresholds for the velocity-ratio controller, each with a verdict
    assert "RMS path error <= 5 mm" in findings and "RMS path error <= 10 mm" in findings
    # every controller that did not complete the circle is named
    for label, e in c.items():
        if not e["task_completed"]:
            assert label in findings.split("Every controller completes the task on the circle")[1]


def test_path_figure_legend_does_not_call_a_run_completed(rep):
    """The run's status words ("within motor limits", ...) are not the task's."""
    from cobot_design.experiments.figures import STATUS_WORDS, plot_paths

    fig = plot_paths(rep.results["circle"])
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert not any("completed" in t for t in labels)
    r = rep.results["circle"]["velocity-ratio"]
    mine = [t for t in labels if t.startswith("velocity-ratio (")]
    assert len(mine) == 1 and f"; {STATUS_WORDS[r.status]};" in mine[0]


def test_no_robustness_study_writes_no_robustness_file(rep, tmp_path):
    files = write_reproduction(rep, tmp_path)
    assert "robustness" not in files and not (tmp_path / "robustness.json").exists()
    assert "Robustness study: not run." in files["report"].read_text()
