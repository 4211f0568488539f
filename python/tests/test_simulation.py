"""The Simulation API on paper_sim: stepping, the two halves, the state
against the model's identities, the signals, the summary and the
recording."""

from __future__ import annotations

import os

import numpy as np
import pytest

import coteleop
from conftest import PAPER_SIM


def short(**kw) -> coteleop.Simulation:
    return coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.5}, **kw)


def test_names_time_and_steps():
    sim = short()
    assert sim.robots == ["master", "slave1", "slave2"]
    assert sim.roles == {"master": "master", "slave1": "slave", "slave2": "slave"}
    assert sim.dofs == {"master": 2, "slave1": 2, "slave2": 2}
    assert sim.dt == pytest.approx(1e-3)
    assert sim.total_steps == 500
    assert (sim.time, sim.step_count) == (0.0, 0)
    sim.step()
    sim.step(9)
    assert sim.step_count == 10
    assert sim.time == pytest.approx(10 * sim.dt)
    sim.step(10_000)  # stops at the end of the run
    assert sim.step_count == 500 and sim.finished
    assert sim.controller == "hosmc"
    assert sim.task.slaves == ["slave1", "slave2"] and sim.task.master == "master"


def test_state_satisfies_the_model_identities():
    sim = short()
    sim.step(50)
    s = sim.state("slave1")
    n, k = len(s.q), len(s.x)
    assert (n, k) == (2, 2) and s.axes == ["x", "z"]
    assert s.M.shape == (n, n) and np.allclose(s.M, s.M.T)
    assert np.all(np.linalg.eigvalsh(s.M) > 0)
    # xd = J qd, and the task inertia is (J M^-1 J^T)^-1.
    assert np.allclose(s.xd, s.J @ s.qd, rtol=1e-12, atol=1e-15)
    assert np.allclose(s.M_x, np.linalg.inv(s.J @ np.linalg.solve(s.M, s.J.T)), rtol=1e-9)
    # Jbar = M^-1 J^T M_x is J^-1 on this square arm; G_x = Jbar^T g.
    assert np.allclose(s.Jbar, np.linalg.inv(s.J), rtol=1e-9)
    assert np.allclose(s.G_x, s.Jbar.T @ s.g, rtol=1e-9)
    assert s.C.shape == (n, n)
    assert s.jacobian_6d.shape == (6, n)
    assert np.allclose(s.J, s.jacobian_6d[[0, 2], :])
    assert s.ee_pose.shape == (4, 4) and np.allclose(s.ee_pose[:3, 3][[0, 2]], s.x)
    assert s.true_q is None  # exact sensors
    assert s.time == pytest.approx(49 * sim.dt)


def test_jacobian_against_finite_differences():
    # Two readings one step apart: x(q1) - x(q0) = J(q0) (q1 - q0) to first
    # order, the kinematics against the binding's Jacobian rows and columns.
    sim = short()
    sim.step(20)
    s0 = sim.state("slave2")
    sim.step()
    s1 = sim.state("slave2")
    dq, dx = s1.q - s0.q, s1.x - s0.x
    assert np.linalg.norm(dq) > 1e-6
    assert np.linalg.norm(dx - s0.J @ dq) < 1e-3 * np.linalg.norm(dx)


def test_commands_between_the_halves_are_applied():
    a, b = short(), short()
    a.step_control()
    b.step_control()
    assert np.array_equal(a.commands["slave1"], b.commands["slave1"])
    cmds = b.commands
    cmds["slave1"][:] = 0.25  # in place, the live array
    b.step_apply()
    a.step_apply()
    assert np.array_equal(b.applied["slave1"], [0.25, 0.25])
    assert not np.array_equal(a.applied["slave1"], b.applied["slave1"])
    assert np.array_equal(a.applied["master"], b.applied["master"])
    # Assigning a dict replaces the named robots' commands.
    b.step_control()
    b.commands = {"slave2": np.array([0.5, -0.5])}
    b.step_apply()
    assert np.array_equal(b.applied["slave2"], [0.5, -0.5])


def test_halves_out_of_order_are_refused():
    sim = short()
    with pytest.raises(RuntimeError, match="step_control"):
        sim.step_apply()
    sim.step_control()
    with pytest.raises(RuntimeError, match="step_apply"):
        sim.step_control()
    with pytest.raises(RuntimeError, match="step_apply"):
        sim.step()
    sim.step_apply()
    sim.step()


def test_bad_commands_name_the_robot():
    sim = short()
    sim.step_control()
    with pytest.raises(ValueError, match="slave1.*3 values.*2 joints"):
        sim.commands = {"slave1": [1.0, 2.0, 3.0]}
    with pytest.raises(ValueError, match="slave2.*NaN"):
        sim.commands = {"slave2": [float("nan"), 0.0]}
    with pytest.raises(KeyError, match="nobody"):
        sim.commands = {"nobody": [0.0, 0.0]}
    with pytest.raises(KeyError, match="nobody"):
        sim.state("nobody")


def test_signals_are_the_loop_port():
    sim = short()
    sim.step(100)
    sig = sim.signals()
    for key in ["x_m", "x_l", "x_d", "x_s", "x_s_desired", "e_l", "e_s", "e_m"]:
        assert isinstance(sig[key], np.ndarray), key
    assert sig["x_m"].shape == (2,) and sig["x_s"].shape == (2,)
    assert np.allclose(sig["e_l"], sig["x_l"] - sig["x_d"], atol=1e-15)
    assert np.allclose(sig["e_s"], sig["x_s"] - sig["x_s_desired"], atol=1e-15)
    assert sig["delay_forward_s"] > 0.0
    # joint_pd publishes none.
    assert coteleop.Simulation(PAPER_SIM, set={"control.kind": "joint_pd"}).signals() is None


def test_summary_at_any_time_and_run_to_the_end():
    sim = short()
    sim.step(100)
    early = sim.summary()
    assert early["steps"] == 100 and early["controller"] == "hosmc"
    done = sim.run()
    assert done["steps"] == 500 and sim.finished
    assert done["sim_time_s"] == pytest.approx(0.5)
    assert sim.summary()["steps"] == 500


def test_recording_is_finished_and_reads_back(tmp_path):
    rrd = tmp_path / "run.rrd"
    with short(rrd=rrd) as sim:
        sim.step(200)
        assert not rrd.exists()  # still the .partial
    assert rrd.exists() and not (tmp_path / "run.rrd.partial").exists()
    rec = coteleop.read_recording(rrd)
    assert rec.summary["steps"] == 200
    e_l = rec.series["/signals/errors/locked"]
    assert e_l.values.shape[1] == 2 and len(e_l.t) == e_l.values.shape[0] > 0
    assert e_l.t[-1] == pytest.approx(0.199)
    # run() finishes it too, and the summary names it.
    rrd2 = tmp_path / "whole.rrd"
    summary = short(rrd=rrd2).run()
    assert summary["rrd"] == str(rrd2) and rrd2.exists()


def test_read_recording_refuses_a_non_recording(tmp_path):
    bad = tmp_path / "x.rrd"
    bad.write_bytes(b"not a recording at all")
    with pytest.raises(ValueError, match="x.rrd"):
        coteleop.read_recording(bad)
    with pytest.raises(OSError):
        coteleop.read_recording(tmp_path / "missing.rrd")


def test_writes_into_several_robots_commands_all_apply():
    sim = short()
    sim.step_control()
    sim.commands["slave1"][:] = 1.0
    sim.commands["slave2"][:] = 2.0  # a second read keeps the first write
    sim.step_apply()
    assert np.array_equal(sim.applied["slave1"], [1.0, 1.0])
    assert np.array_equal(sim.applied["slave2"], [2.0, 2.0])


@pytest.mark.parametrize("where", ["folder", "device"])
def test_a_recording_path_that_is_no_file_is_refused_at_once(tmp_path, where):
    path = tmp_path if where == "folder" else "/dev/null"
    with pytest.raises(OSError, match="folder|not a regular file"):
        short(rrd=path)
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")
