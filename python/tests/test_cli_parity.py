"""The Python API against the CLI: the same summary for the same scene,
the same scene errors, the same recording."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

import coteleop
from conftest import PAPER_EXPERIMENT, PAPER_SIM, REPO, cli, cli_summary

# What differs between two runs of the same scene: the wall clock, and
# the recording's path (none here).
UNTIMED = {"wall_time_s", "real_time_factor"}


@pytest.mark.parametrize(
    "scene, sets",
    [
        (PAPER_SIM, ["sim.duration_s=3"]),
        (PAPER_SIM, ["sim.duration_s=2", "control.kind=pd", "sensors.profile=\"industrial\""]),
        (PAPER_EXPERIMENT, ["sim.duration_s=2"]),
    ],
)
def test_summary_equals_the_cli_summary(tmp_path, scene, sets):
    expected = cli_summary(tmp_path, scene, *sets)
    over = {}
    for s in sets:
        k, v = s.split("=", 1)
        over[k] = json.loads(v) if v[0] in "\"0123456789-[" else v
    got = coteleop.Simulation(scene, set=over).run()
    assert set(got) == set(expected)
    for k in set(got) - UNTIMED:
        assert got[k] == expected[k], k


def test_scene_errors_are_the_cli_errors_all_at_once(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (REPO / "scenes" / "paper_sim.toml").read_text()
    bad.write_text(text.replace("dt_s = 0.001", "dt_s = -0.001").replace("duration_s = 20.0", "duration_s = -5.0"))
    cli_out = cli("run", str(bad), "--no-record", check=False)
    assert cli_out.returncode == 2
    with pytest.raises(coteleop.SceneError) as e:
        coteleop.Simulation(str(bad))
    message = str(e.value)
    # The CLI prints each with "error: " before it.
    cli_lines = [line.removeprefix("error: ") for line in cli_out.stderr.splitlines()]
    assert message.splitlines() == cli_lines
    assert "bad.toml:36:1: sim.dt_s: must be in" in message
    assert "bad.toml:37:1: sim.duration_s: must be > 0 s, got -5" in message


def test_a_bad_override_is_a_scene_error():
    with pytest.raises(coteleop.SceneError, match=r"--set sim\.duration_s: must be > 0"):
        coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": -1.0})
    with pytest.raises(coteleop.SceneError, match=r"unknown controller \"bogus\""):
        coteleop.Simulation(PAPER_SIM, set={"control.kind": "bogus"})
    with pytest.raises(coteleop.SceneError, match="unknown field `duratoin_s`"):
        coteleop.Simulation(PAPER_SIM, set={"sim.duratoin_s": 1.0})
    with pytest.raises(TypeError, match=r"set\['sim.duration_s'\]"):
        coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": object()})
    with pytest.raises(coteleop.SceneError, match="cannot read scene"):
        coteleop.Simulation(str(REPO / "scenes" / "no_such_scene.toml"))


def test_overrides_take_python_values():
    sim = coteleop.Simulation(
        PAPER_SIM,
        set={"sim.duration_s": 1, "sponge.resolution": [3, 3, 3], "control.kind": "joint_pd", "sim.seed": np.int64(7)},
    )
    assert sim.total_steps == 1000 and sim.controller == "joint_pd"


def test_the_interpreter_is_released_while_rust_steps():
    # While one thread is inside step(), another runs Python and finds
    # the simulation busy: it could not if step() held the interpreter.
    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 4.0})
    seen_busy = threading.Event()
    worker = threading.Thread(target=lambda: sim.step(4000))
    worker.start()
    while worker.is_alive() and not seen_busy.is_set():
        try:
            sim.step_count
        except RuntimeError as e:
            assert "busy" in str(e)
            seen_busy.set()
    worker.join()
    assert seen_busy.is_set()
    assert sim.step_count == 4000


def test_two_threads_two_simulations_same_numbers():
    def run(out, i):
        out[i] = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 1.0}).run()

    alone = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 1.0}).run()
    both = [None, None]
    threads = [threading.Thread(target=run, args=(both, i)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for s in both:
        for k in set(alone) - UNTIMED:
            assert s[k] == alone[k], k


def test_sweep_runs_a_study_and_returns_the_merged_table(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(
        f"""scene = "{PAPER_SIM}"
seeds = 1
record = "none"
set = ["sim.duration_s=0.2"]
metrics = ["locked_error_rms_m"]

[[axis]]
key = "control.kind"
values = ["hosmc", "pd"]
"""
    )
    table = coteleop.sweep(study, jobs=2, out=tmp_path / "s")
    assert table == tmp_path / "s.parquet" and table.exists()
    same = cli("sweep", "compare", str(table), str(table))
    assert same.returncode == 0 and "2 runs" in same.stdout
    with pytest.raises(coteleop.StudyError):
        coteleop.sweep(study, jobs=1, out=tmp_path / "s")  # already ran: resume=True
    assert coteleop.sweep(study, out=tmp_path / "s", resume=True) == table
