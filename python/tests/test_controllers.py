"""Controllers written in Python: bit-for-bit against the Rust kind of the
same law, the decentralized PD example against its Rust twin, and every
way a controller can go wrong."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import coteleop
from conftest import PAPER_EXPERIMENT, PAPER_SIM, REPO


class JointPd:
    """tau = kp (q0 - q) + kd (0 - qd) + g: the joint_pd kind's arithmetic,
    operation for operation."""

    def __init__(self, kp=50.0, kd=5.0):
        self.kp, self.kd = kp, kd
        self.updates = 0

    def control(self, inp):
        self.updates += 1
        return {n: self.kp * (r.q0 - r.q) + self.kd * (0.0 - r.qd) + r.g for n, r in inp.robots.items()}


def test_python_pd_equals_the_rust_joint_pd_bit_for_bit():
    over = {"control.kind": "joint_pd", "sim.duration_s": 1.0}
    rust, py = coteleop.Simulation(PAPER_SIM, set=over), coteleop.Simulation(PAPER_SIM, set=over)
    pd = JointPd()
    py.set_controller(pd)
    assert py.controller == "JointPd"
    for k in range(1000):
        rust.step()
        py.step()
        for name in rust.robots:
            assert np.array_equal(rust.applied[name], py.applied[name]), (k, name)
    assert pd.updates == 1000
    for name in rust.robots:
        assert np.array_equal(rust.state(name).q, py.state(name).q)
        assert np.array_equal(rust.state(name).qd, py.state(name).qd)


def test_the_input_carries_state_task_and_channel():
    seen = {}

    class Probe:
        def init(self, inp):
            seen["init_t"] = inp.t

        def control(self, inp):
            seen.setdefault("first", inp)
            r = inp.robots["slave1"]
            assert r.M_x is not None and r.J.shape == (2, 2)
            assert inp.channel.master_x.shape == (2,)
            assert set(inp.channel.slaves_x) == {"slave1", "slave2"}
            assert inp.task.slaves == ["slave1", "slave2"]
            assert inp.x_s_desired.shape == (2,)
            return {}

    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.05})
    sim.set_controller(Probe())
    sim.run()
    first = seen["first"]
    assert seen["init_t"] == 0.0 and first.t == 0.0 and first.dt == pytest.approx(1e-3)
    assert list(first.robots) == ["master", "slave1", "slave2"]
    # A robot left out gets no torque.
    assert np.array_equal(sim.applied["slave1"], [0.0, 0.0])


def test_decentralized_pd_example_matches_its_rust_twin():
    # python/examples/decentralized_pd.py is examples/custom_controller.rs's
    # law; the two sum in other orders, so they agree to rounding, not bits.
    sys.path.insert(0, str(REPO / "python" / "examples"))
    import decentralized_pd

    ours = decentralized_pd.run(PAPER_SIM)
    out = subprocess.run(
        ["cargo", "run", "--release", "-q", "--example", "custom_controller", "--", PAPER_SIM],
        cwd=REPO, check=True, capture_output=True, text=True,
    )
    rust = json.loads(out.stdout)
    assert (ours["controller"], rust["controller"]) == ("delayed_pd", "delayed_pd")
    for key in ["locked_error_rms_m", "shape_error_rms_m", "master_error_rms_m", "channel_energy_max_j"]:
        assert ours[key] == pytest.approx(rust[key], rel=1e-9, abs=1e-15), key
    assert 0.0 < ours["locked_error_rms_m"] < 0.01


@pytest.mark.parametrize(
    "returned, error, words",
    [
        (lambda inp: {"slave1": [1.0]}, ValueError, r"robot 'slave1' has 1 values; it has 2 joints"),
        (lambda inp: {"slave2": [0.0, float("nan")]}, ValueError, r"robot 'slave2' is NaN at joint 1"),
        (lambda inp: {"slave1": [float("inf"), 0.0]}, ValueError, r"robot 'slave1' is inf at joint 0"),
        (lambda inp: {"arm9": [0.0, 0.0]}, ValueError, r"'arm9', which is not a robot"),
        (lambda inp: [1.0, 2.0], TypeError, r"returned a value of type list"),
        (lambda inp: {"slave1": "torque"}, TypeError, r"robot 'slave1' is of type str"),
        (lambda inp: {"slave1": np.zeros((2, 2))}, TypeError, r"robot 'slave1'"),
    ],
)
def test_a_bad_return_value_names_the_robot(returned, error, words):
    class Bad:
        def control(self, inp):
            return returned(inp)

    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.1})
    sim.set_controller(Bad())
    with pytest.raises(error, match=words):
        sim.step(5)
    # The run stopped there: it says so, and stays readable.
    with pytest.raises(coteleop.SimulationError, match="stopped"):
        sim.step()
    assert sim.summary()["steps"] == 0


def test_an_exception_inside_control_is_raised_as_itself():
    class Boom(Exception):
        pass

    class Raises:
        def control(self, inp):
            if inp.t >= 0.0095:
                raise Boom("the law blew up")
            return {}

    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.1})
    sim.set_controller(Raises())
    with pytest.raises(Boom, match="the law blew up"):
        sim.run()
    assert sim.step_count == 10


def test_an_exception_in_init_is_raised_by_set_controller():
    class BadInit:
        def init(self, inp):
            raise KeyError("no such gain")

        def control(self, inp):
            return {}

    sim = coteleop.Simulation(PAPER_SIM)
    with pytest.raises(KeyError, match="no such gain"):
        sim.set_controller(BadInit())
    with pytest.raises(TypeError, match="control"):
        coteleop.Simulation(PAPER_SIM).set_controller(object())


def test_bad_signals_are_named():
    class BadSignals(JointPd):
        def signals(self):
            return {"e_l": [0.0, 0.0, 0.0]}

    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.1})
    sim.set_controller(BadSignals())
    with pytest.raises(ValueError, match=r"signals\(\)\['e_l'\] has 3 values; it needs 2"):
        sim.step()


def test_reading_the_simulation_from_its_own_controller_is_refused():
    class Reentrant:
        def control(self, inp):
            sim.state("slave1")
            return {}

    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.1})
    sim.set_controller(Reentrant())
    with pytest.raises(RuntimeError, match="busy"):
        sim.step()


def test_python_controller_on_paper_experiment():
    sys.path.insert(0, str(REPO / "python" / "examples"))
    import decentralized_pd

    s = decentralized_pd.run(PAPER_EXPERIMENT, set={"sim.duration_s": 3.0})
    assert s["controller"] == "delayed_pd" and s["warnings"] == []
    assert 0.0 < s["locked_error_rms_m"] < 0.01


def test_a_failed_init_ends_the_run():
    class BadInit:
        def init(self, inp):
            raise RuntimeError("bad start")

        def control(self, inp):
            raise AssertionError("never called")

    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.1})
    with pytest.raises(RuntimeError, match="bad start"):
        sim.set_controller(BadInit())
    with pytest.raises(coteleop.SimulationError, match="init failed"):
        sim.step()


def test_non_finite_signals_are_refused():
    class NanSignals(JointPd):
        def signals(self):
            return {"e_l": [float("nan"), 0.0]}

    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.1})
    sim.set_controller(NanSignals())
    with pytest.raises(ValueError, match=r"signals\(\)\['e_l'\] is NaN at 0"):
        sim.step()


def test_a_joint_space_law_gets_no_task_dynamics():
    seen = {}

    class Joint(JointPd):
        needs_task_dynamics = False

        def control(self, inp):
            seen["r"] = inp.robots["slave1"]
            return super().control(inp)

    sim = coteleop.Simulation(PAPER_SIM, set={"sim.duration_s": 0.1})
    sim.set_controller(Joint())
    sim.step()
    r = seen["r"]
    assert r.M_x is None and r.Jbar is None and "needs_task_dynamics" in r.task_error
    assert r.J.shape == (2, 2) and r.g.shape == (2,)
