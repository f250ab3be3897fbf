"""The contact criteria of a walk: single support, touchdowns, the verdict."""

import numpy as np
import pytest

from saurian_drake.experiments.analysis import (
    TOUCHDOWN_WINDOW_S,
    stance_forces,
    touchdown_impulses,
    touchdown_mask,
)
from saurian_drake.experiments.campaign import passed


def _arrays():
    """1 kHz samples with exchanges at 0.3 s and 0.6 s; 20 N, 4 N on the stance foot."""
    t = np.arange(0.0, 0.9, 1e-3)
    step = (t >= 0.3).astype(float) + (t >= 0.6)
    last = np.zeros((len(t), 5))
    last[t >= 0.3, 0], last[t >= 0.6, 0] = 0.3, 0.6
    forces = np.zeros((len(t), 2, 2))
    stance = step % 2
    forces[np.arange(len(t)), stance.astype(int)] = [4.0, 20.0]
    return {"t": t, "step_count": step, "last_step": last, "foot_forces": forces, "stance": stance}


def test_touchdown_windows_follow_each_exchange():
    arrays = _arrays()
    mask = touchdown_mask(arrays)
    t = arrays["t"]
    expected = ((t >= 0.3) & (t < 0.3 + TOUCHDOWN_WINDOW_S)) | (
        (t >= 0.6) & (t < 0.6 + TOUCHDOWN_WINDOW_S)
    )
    np.testing.assert_array_equal(mask, expected)
    impulses = touchdown_impulses(arrays, stance_forces(arrays))
    np.testing.assert_allclose(impulses, [[4.0 * 0.02, 20.0 * 0.02]] * 2, rtol=1e-9)
    # A log that ends inside a window (at the exchange it stops on) has no
    # impulse for it.
    ending = {k: v[: int(0.61 / 1e-3)] for k, v in arrays.items()}
    impulses = touchdown_impulses(ending, stance_forces(ending))
    np.testing.assert_allclose(impulses, [[4.0 * 0.02, 20.0 * 0.02]], rtol=1e-9)


def _metrics(**changes):
    m = {
        "fell": False,
        "min_normal_force_N": 20.0,
        "max_friction_ratio": 0.4,
        "max_impulse_ratio": 0.3,
    }
    m.update(changes)
    return m


@pytest.mark.parametrize(
    "changes, ok",
    [
        ({}, True),
        ({"fell": True}, False),
        ({"min_normal_force_N": 0.0}, False),  # the stance foot lifted
        ({"max_friction_ratio": 0.6}, False),  # on the cone: the foot slides
        ({"max_friction_ratio": 0.56}, True),  # inside it, with the 5 % margin
        ({"max_impulse_ratio": 0.6}, False),  # a touchdown that slides
    ],
)
def test_pass_criterion(changes, ok):
    assert passed(_metrics(**changes), friction=0.6) is ok


def test_report_lists_campaign_limits_and_sweeps():
    from saurian_drake.experiments.report import limits_html, limits_lines

    results = {
        "limits": [
            {
                "label": "step up (m)",
                "largest_passing": 0.02,
                "first_failing": 0.0225,
                "beyond_search": False,
            },
            {
                "label": "mass scale down (-)",
                "largest_passing": 0.4,
                "first_failing": None,
                "beyond_search": True,
            },
        ],
        "sweep_summary": [
            {
                "label": "edge position (m)",
                "values": [0.5, 0.6],
                "passed": [True, False],
                "pass_fraction": 0.5,
            },
        ],
        "ultimate_bound_rho": 0.1234,
    }
    text = "\n".join(limits_lines([results]))
    assert "| step up (m) | 0.02 | 0.0225 |" in text
    assert "| mass scale down (-) | 0.4 | beyond the search |" in text
    assert "| edge position (m) | 50% | 0.5 pass, 0.6 FAIL |" in text
    assert "ρ (Sec. 4) over the passing runs: 0.123" in text
    page = limits_html([results])
    assert page.count("<table>") == 2 and "<td>beyond the search</td>" in page
    assert "<td>0.5 pass, 0.6 FAIL</td>" in page
    assert limits_lines([]) == [] and limits_html([]) == ""


def test_report_refuses_a_campaign_folder_without_results(tmp_path):
    import subprocess
    import sys

    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "saurian_drake.cli",
            "report",
            "--campaign",
            str(tmp_path),
            "--output",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2 and "no results.json" in run.stderr
    assert "Traceback" not in run.stderr and not (tmp_path / "out").exists()


def test_report_sets_the_gait_libraries_side_by_side():
    from saurian_drake.experiments.report import (
        EXPERIMENTS,
        paper_speed_met,
        scenario_file,
        side_by_side,
    )

    names = [e.name for e in EXPERIMENTS]
    efficient = {
        "library": "efficient",
        "experiments": {n: {"ours": f"e{i}", "passed": True} for i, n in enumerate(names)},
    }
    paper = {"library": "paper", "experiments": {names[0]: {"ours": "p0", "passed": False}}}
    head, rows = side_by_side([efficient, paper])
    assert head == (
        "experiment",
        "the paper",
        "efficient: ours",
        "efficient: result",
        "paper: ours",
        "paper: result",
    )
    assert len(rows) == len(EXPERIMENTS)
    assert rows[0] == (names[0], EXPERIMENTS[0].paper, "e0", "pass", "p0", "FAIL")
    assert rows[1][2:] == ("e1", "pass", "—", "—")  # not run on the paper library
    # The nominal walk of each library, and the paper's speed criterion (±3 %).
    assert scenario_file(EXPERIMENTS[0], "efficient").name == "walk.yaml"
    assert scenario_file(EXPERIMENTS[0], "paper").name == "walk_paper.yaml"
    assert scenario_file(EXPERIMENTS[1], "paper").name == EXPERIMENTS[1].scenario
    assert paper_speed_met(0.408) and paper_speed_met(0.432)
    assert not paper_speed_met(0.406) and not paper_speed_met(0.434)


def test_a_robots_experiments_are_its_folders_with_their_own_magnitudes():
    """`saurian report --robot rabbit` walks diagrams/rabbit/ (its scaled
    disturbances), titled with their magnitudes, into report_rabbit.*;
    the default robot's titles are the paper's experiments'."""
    from saurian_drake.experiments.report import (
        EXPERIMENTS,
        experiments_folder,
        page_name,
        robot_experiments,
        scenario_file,
    )
    from saurian_drake.systems.scenario import load_scenario

    def titles(robot):
        return {
            e.scenario: e.title(load_scenario(scenario_file(e, "", robot)))
            for e in robot_experiments(robot)
        }

    assert robot_experiments() == EXPERIMENTS
    saurian = titles(None)
    assert saurian["push_forward.yaml"] == "push +0.4 N"
    assert saurian["push_backward.yaml"] == "push -0.4 N"
    assert saurian["stairs.yaml"] == "stairs ±10 mm"
    assert saurian["torque_impulse.yaml"] == "torque impulses ±2 N·m"
    rabbit = titles("rabbit")
    assert "physical.yaml" not in rabbit  # the AK80-9 robot is Saurian's alone
    assert rabbit["push_forward.yaml"] == "push +2.4 N"
    assert rabbit["stairs.yaml"] == "stairs ±21.6 mm"
    assert rabbit["torque_impulse.yaml"] == "torque impulses ±26 N·m"
    assert experiments_folder("rabbit").name == "rabbit"
    for e in robot_experiments("rabbit"):
        assert load_scenario(scenario_file(e, "rabbit", "rabbit")).robot == "rabbit"
    assert page_name() == "report" and page_name("rabbit") == "report_rabbit"
