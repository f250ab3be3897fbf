"""Run folders written earlier: what `saurian replay` and `saurian compare` read.

A run folder is what `saurian walk` or `saurian hardware` writes: `log.npz`
(the walk's logs, one row per controller sample, `walk.WalkResult.logs`) and
`metrics.json`. Each also writes `run.json` (`write_run_record`, after the
run): the robot and the terrain it walked, which the log alone does
not name and a replay draws. `load_run` reads a folder and raises
NotARunError, naming the folder and what is missing, for one that is none.
"""

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np

from saurian_drake.errors import SaurianError
from saurian_drake.model.resources import shipped_robots
from saurian_drake.systems.terrain import make_profile

RUN_RECORD = "run.json"
LOG = "log.npz"
METRICS = "metrics.json"
# What every run's log holds (the measured state and the controller's outputs).
REQUIRED_LOGS = (
    "t",
    "hip_xz",
    "q_T",
    "joints",
    "hip_rates",
    "q_T_rate",
    "joint_rates",
    "torques",
    "references",
    "tracking_error",
    "step_count",
    "last_step",
)


class NotARunError(SaurianError):
    """A folder that is not a run folder (or a damaged one)."""


@dataclasses.dataclass
class RunFolder:
    """A run read back: `logs` (named arrays, `WalkResult.logs`), `metrics`
    (metrics.json) and `record` (run.json, or None: a walk's folder)."""

    path: Path
    logs: dict
    metrics: dict
    record: dict | None

    @property
    def hardware(self) -> dict | None:
        """The metrics' `hardware` section (None: a simulated walk)."""
        return self.metrics.get("hardware")

    @property
    def kind(self) -> str:
        """How the run was made, for a person: "simulated walk", "hardware
        (emulated, real time)", ..."""
        hardware = self.hardware
        if hardware is None:
            return "simulated walk"
        mode = (hardware.get("timing") or {}).get("mode") or "hardware"
        return f"hardware ({'emulated, ' if hardware.get('emulated') else ''}{mode})"

    @property
    def label(self) -> str:
        """The folder's name and its kind: how figures and tables name the run."""
        return f"{self.path.resolve().name} ({self.kind})"

    @property
    def period_s(self) -> float:
        """The log's sample period (s): the controller's."""
        t = self.logs["t"]
        return float(np.median(np.diff(t))) if len(t) > 1 else float("nan")

    @property
    def robot(self) -> str | None:
        """The robot the record names (None: not recorded)."""
        return (self.record or {}).get("robot")

    @property
    def terrain_segments(self) -> np.ndarray | None:
        """The terrain's segments [x0, z0, x1, z1] (m) the record holds (None:
        not recorded)."""
        segments = (self.record or {}).get("terrain_segments")
        return None if segments is None else np.asarray(segments, float).reshape(-1, 4)

    def step_records(self) -> np.ndarray:
        """One row per support-leg exchange: [t, η₁⁻, Θ⁻, step length (m),
        duration (s)] (`analysis.step_records`)."""
        times = self.logs["last_step"][:, 0]
        changed = np.flatnonzero(np.diff(times) != 0) + 1
        return self.logs["last_step"][changed]


def load_run(folder, option: str = "RUN_DIR") -> RunFolder:
    """Reads a run folder; raises NotARunError (one line, naming `option`
    and the folder) for a folder that is not one."""
    path = Path(folder)
    where = f"{option} {folder}"
    if not path.is_dir():
        what = "is a file" if path.exists() else "does not exist"
        raise NotARunError(
            f"{where}: {what}; name a run folder (`saurian walk`'s or "
            "`saurian hardware`'s --output)"
        )
    missing = [name for name in (LOG, METRICS) if not (path / name).is_file()]
    if missing:
        raise NotARunError(
            f"{where}: not a run folder (no {' or '.join(missing)}; `saurian walk` and "
            "`saurian hardware` write them into their --output)"
        )
    try:
        with np.load(path / LOG) as data:
            logs = {name: data[name] for name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise NotARunError(f"{where}: {LOG} is not a run's log ({e})") from None
    absent = [name for name in REQUIRED_LOGS if name not in logs]
    if absent:
        raise NotARunError(f"{where}: {LOG} is not a walk's log (no {', '.join(absent)})")
    if len(logs["t"]) < 2:
        raise NotARunError(f"{where}: {LOG} holds {len(logs['t'])} samples: nothing to show")
    metrics = _json(path / METRICS, where)
    record = _json(path / RUN_RECORD, where) if (path / RUN_RECORD).is_file() else None
    return RunFolder(path=path, logs=logs, metrics=metrics, record=record)


def _json(path: Path, where: str) -> dict:
    try:
        value = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise NotARunError(f"{where}: {path.name} is not a run's JSON ({e})") from None
    if not isinstance(value, dict):
        raise NotARunError(f"{where}: {path.name} is not a run's JSON (not an object)")
    return value


def run_record(scenario, kind: str) -> dict:
    """What a replay needs beside the log: the robot (a shipped name, or its
    folder made absolute) and the terrain's segments (m)."""
    robot = str(scenario.robot)
    if robot not in shipped_robots():
        robot = str(Path(robot).resolve())
    return {
        "kind": kind,
        "robot": robot,
        "terrain_segments": make_profile(scenario.terrain).segments.tolist(),
        "controller_period_s": scenario.controller.period_s,
    }


def write_run_record(folder: Path, scenario, kind: str) -> Path:
    """Writes run.json (`run_record`) into `folder`; returns its path."""
    path = Path(folder) / RUN_RECORD
    path.write_text(json.dumps(run_record(scenario, kind), indent=2) + "\n")
    return path
