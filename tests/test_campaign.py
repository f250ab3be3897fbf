"""The campaign runner: bisection, engines, spec errors."""

from pathlib import Path

import pytest

from saurian_drake.errors import ScenarioError
from saurian_drake.experiments.campaign import (
    Bisection,
    Engine,
    bisect_all,
    run_campaign,
    set_field,
)
from saurian_drake.systems.scenario import load_scenario

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"


def test_bisection_finds_the_limit_of_a_synthetic_stand_in():
    up, down = 0.0123, -0.0271  # the stand-in passes strictly inside these
    searches = [
        Bisection(fields=["x"], start=0.0, limit=0.05, tolerance=0.001),
        Bisection(fields=["x"], start=0.0, limit=-0.05, tolerance=0.001),
        Bisection(fields=["x"], start=0.0, limit=0.01, tolerance=0.001),
    ]
    calls = []

    def evaluate(pairs):
        calls.append(len(pairs))
        return [down < v < up for _, v in pairs]

    dut = bisect_all(searches, evaluate)
    assert up - 0.001 <= dut[0]["largest_passing"] < up <= dut[0]["first_failing"]
    assert down < dut[1]["largest_passing"] <= down + 0.001
    assert dut[2]["beyond_search"] and dut[2]["largest_passing"] == 0.01
    assert max(calls) == 3 and sum(calls) < 25  # searches run side by side


def test_set_field_reaches_nested_and_indexed_fields():
    scenario = load_scenario(DIAGRAMS / "step.yaml")
    set_field(scenario, "terrain.steps[0].height_m", 0.007)
    set_field(scenario, "disturbances.hip_force_N[0]", -0.3)
    set_field(scenario, "plant.model.torso.mass", 1.1)
    assert scenario.terrain.steps[0].height_m == 0.007
    assert scenario.disturbances.hip_force_N == [-0.3, 0.0]
    assert scenario.plant.model.torso.mass == 1.1
    with pytest.raises(ScenarioError, match="plant.modle.torso"):
        set_field(scenario, "plant.modle.torso.mass", 1.0)


def _small_spec(tmp_path) -> Path:
    spec = tmp_path / "small.yaml"
    spec.write_text(
        f"scenario: {DIAGRAMS / 'walk.yaml'}\n"
        "steps: 3\n"
        "sweeps:\n"
        "  - {fields: ['disturbances.hip_force_N[0]'], values: [-0.3, 0.3]}\n"
    )
    return spec


def test_results_do_not_depend_on_the_engine(tmp_path):
    from distributed import LocalCluster

    spec = _small_spec(tmp_path)
    results = []
    for engine in (Engine(in_process=True, progress=False), Engine(workers=2, progress=False)):
        try:
            results.append(run_campaign(spec, engine))
        finally:
            engine.close()
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        engine = Engine(scheduler=cluster.scheduler_address, progress=False)
        try:
            results.append(run_campaign(spec, engine))
        finally:
            engine.close()
    first = results[0]
    assert len(first["sweeps"]) == 2 and first["nominal"]["steps"] == 3
    for other in results[1:]:
        assert other["nominal"] == first["nominal"]
        assert other["sweeps"] == first["sweeps"]
    # The pushes change the walk: the runs are not all the same one.
    speeds = {r["mean_speed_mps"] for r in first["sweeps"]}
    assert len(speeds) == 2


def test_a_malformed_spec_names_the_bad_field(tmp_path):
    spec = tmp_path / "bad.yaml"
    spec.write_text("scenario: walk.yaml\nbisections:\n  - {fields: [x], tolerence: 0.1}\n")
    with pytest.raises(ScenarioError, match=r"bisections\[0\]\.tolerence"):
        run_campaign(spec, Engine(in_process=True, progress=False))
    spec.write_text(
        f"scenario: {DIAGRAMS / 'walk.yaml'}\n"
        "sweeps:\n  - {fields: [terrain.hieght_m], values: [0.01]}\n"
    )
    with pytest.raises(ScenarioError, match="terrain.hieght_m"):
        run_campaign(spec, Engine(in_process=True, progress=False))
    spec.write_text(
        f"scenario: {DIAGRAMS / 'walk.yaml'}\n"
        # Quoted: in a flow mapping a plain key cannot hold brackets.
        "sweeps:\n  - {fields: [steps], values: [3],\n"
        "     holding: {'disturbances.hip_forse_N[0]': 0.1}}\n"
    )
    with pytest.raises(ScenarioError, match=r"no 'hip_forse_N' here"):
        run_campaign(spec, Engine(in_process=True, progress=False))


def test_held_fields_apply_to_every_run_of_a_sweep(tmp_path, monkeypatch):
    """`holding:` sets its fields in each run, beside the swept field."""
    import saurian_drake.experiments.campaign as campaign

    seen = []

    def fake_run(job):
        seen.append(dict(job.overrides))
        return {"passed": True, "z_minus": [[0.95, 1.37]] * 4, "overrides": dict(job.overrides)}

    monkeypatch.setattr(campaign, "run_job", fake_run)
    spec = tmp_path / "held.yaml"
    spec.write_text(
        f"scenario: {DIAGRAMS / 'step.yaml'}\n"
        "sweeps:\n"
        "  - fields: [terrain.start_x_m]\n"
        "    values: [0.5, 0.6]\n"
        '    holding: {"terrain.steps[0].height_m": 0.01}\n'
    )
    results = run_campaign(spec, Engine(in_process=True, progress=False))
    assert seen[1:] == [
        {"terrain.steps[0].height_m": 0.01, "terrain.start_x_m": 0.5},
        {"terrain.steps[0].height_m": 0.01, "terrain.start_x_m": 0.6},
    ]
    (summary,) = results["sweep_summary"]
    assert summary["passed"] == [True, True] and summary["pass_fraction"] == 1.0
