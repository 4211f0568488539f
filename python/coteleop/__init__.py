"""coteleop: cooperative teleoperation simulation, driven from Python.

A scene (the same TOML files as the ``coteleop`` CLI) becomes a
:class:`Simulation`: step it, read each robot's state and the loop's
signals as numpy arrays, replace its controller with your own Python
object, record it to a Rerun ``.rrd`` file and read the summary the CLI
writes. :func:`sweep` runs a study; :func:`read_recording` reads a
recording's series back.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

from ._coteleop import (
    ChannelSamples,
    ControlInput,
    RobotState,
    SceneError,
    Simulation,
    SimulationError,
    StudyError,
    Task,
    __version__,
    read_recording_raw as _read_recording_raw,
    sweep as _sweep,
)
from ._types import Controller

__all__ = [
    "ChannelSamples",
    "ControlInput",
    "Controller",
    "Recording",
    "RobotState",
    "SceneError",
    "Series",
    "Simulation",
    "SimulationError",
    "StudyError",
    "Task",
    "__version__",
    "read_recording",
    "sweep",
]


@dataclass(frozen=True)
class Series:
    """One recorded entity's scalars: a row per logged step."""

    #: ``sim_time`` of each row, s, shape (n,).
    t: np.ndarray
    #: The values, shape (n, k): a column per line, NaN where a row has none.
    values: np.ndarray
    #: The lines' names (k of them), e.g. ``["x", "z"]``.
    names: List[str]

    def line(self, name: Union[str, int]) -> np.ndarray:
        """The column of line ``name`` (or index), shape (n,)."""
        k = self.names.index(name) if isinstance(name, str) else int(name)
        return self.values[:, k]


@dataclass(frozen=True)
class Recording:
    """What a coteleop recording holds, as ``coteleop plot`` reads it."""

    #: Scalar series by entity path, e.g. ``"/teleop/e_l"``.
    series: Dict[str, Series]
    #: The run's summary (the keys of ``--summary``), or None for a cut file.
    summary: Optional[Dict[str, Any]] = None
    #: Scene, controller and the robots' roles, or None.
    run_info: Optional[Dict[str, Any]] = None
    #: Why reading stopped early (a crashed run's ``.partial``), or None.
    truncated: Optional[str] = None
    #: The file read.
    path: Path = field(default_factory=Path)

    def __getitem__(self, entity: str) -> Series:
        return self.series[entity]

    def __contains__(self, entity: str) -> bool:
        return entity in self.series


def read_recording(path: Union[str, os.PathLike]) -> Recording:
    """Reads every scalar series of a coteleop ``.rrd`` recording (a
    finished file, or a ``.partial`` cut by a crash: what was written before
    the cut). Raises ``OSError`` if the file cannot be read and
    ``ValueError`` if it is not a coteleop recording."""
    raw = _read_recording_raw(os.fspath(path))
    series = {
        entity: Series(t=s["t"], values=s["values"], names=list(s["names"]))
        for entity, s in raw["series"].items()
    }
    return Recording(
        series=series,
        summary=raw["summary"],
        run_info=raw["run_info"],
        truncated=raw["truncated"],
        path=Path(path),
    )


def sweep(
    study_path: Union[str, os.PathLike],
    jobs: Optional[int] = None,
    out: Optional[Union[str, os.PathLike]] = None,
    resume: bool = False,
    progress: bool = False,
) -> Path:
    """Runs a study (the same files as ``coteleop sweep``) on ``jobs``
    threads (default: every core) into the folder ``out`` (default
    ``out/<study name>``), merges its table and returns the path of the
    merged Parquet table, ``<out>.parquet`` beside the folder."""
    table = _sweep(
        os.fspath(study_path),
        jobs=jobs,
        out=None if out is None else os.fspath(out),
        resume=resume,
        progress=progress,
    )
    return Path(table)
