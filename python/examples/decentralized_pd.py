"""A controller of your own, in Python: the decentralized PD of the
passive-decomposition literature on the delayed master (the same law as
the Rust example examples/custom_controller.rs).

Each slave tracks X_m(t - T_f), the master's position as the scene's
channel delivers it, plus the workspace offset and its share of the grasp
shape X_S^d(t) (the shares sum to zero, so the slaves' mean follows the
master), with the model's gravity compensated:
tau = J^T (kp (x_d - x) - kd xd + G_x) plus, on a redundant arm, a
null-space posture hold. The master feels the slaves' mean as it arrives
over the backward channel, U_m = -k_m (X_m - X_L(t - T_b)) - b_m Xdot_m.
It publishes the loop's signals, so the summary carries the locked, shape
and master errors and the channel energy.

    python python/examples/decentralized_pd.py [SCENE ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import coteleop

REPO = Path(__file__).resolve().parents[2]


def task_to_joint(r: coteleop.RobotState, u: np.ndarray, rate_per_s: float = 20.0) -> np.ndarray:
    """tau = J^T U, plus on a redundant arm (I - J^T Jbar^T) tau_0 with
    tau_0 = g + M (-(r/2)^2 (q - q0) - r qd): a posture hold that does not
    disturb the task, and carries the gravity G_x leaves out."""
    tau = r.J.T @ u
    if r.J.shape[1] > r.J.shape[0]:
        assert r.Jbar is not None, r.task_error
        acc = -0.25 * rate_per_s**2 * (r.q - r.q0) - rate_per_s * r.qd
        t0 = r.M @ acc + r.g
        tau += t0 - r.J.T @ (r.Jbar.T @ t0)
    return tau


class DelayedPd:
    name = "delayed_pd"

    def __init__(self, kp=400.0, kd=40.0, k_m=20.0, b_m=2.0):
        self.kp, self.kd, self.k_m, self.b_m = kp, kd, k_m, b_m
        self._signals = None

    def init(self, inp: coteleop.ControlInput) -> None:
        task = inp.task
        if task is None or task.master is None:
            raise ValueError("this controller needs a simulated master and two or more slaves")
        mean = np.mean([inp.robots[s].x for s in task.slaves], axis=0)
        offset = task.workspace_offset
        # Aligned workspaces: the slaves' mean where the master is at the start.
        self.offset = mean - inp.robots[task.master].x if offset is None else offset
        self.energy = 0.0

    def control(self, inp: coteleop.ControlInput) -> dict:
        task, ch = inp.task, inp.channel
        assert task is not None and task.master is not None and ch is not None
        slaves = [inp.robots[s] for s in task.slaves]
        master = inp.robots[task.master]
        x_s_d = inp.x_s_desired
        mean_xd = np.mean([r.xd for r in slaves], axis=0)
        torques, locked_power = {}, 0.0
        for k, r in enumerate(slaves):
            target = ch.master_x + self.offset + task.slave_share(x_s_d, k)
            f = self.kp * (target - r.x) - self.kd * r.xd
            locked_power += f @ mean_xd
            assert r.G_x is not None, r.task_error
            torques[r.name] = task_to_joint(r, f + r.G_x)
        # The master: the slaves' mean as it arrives, offset removed.
        x_l_received = np.mean(list(ch.slaves_x.values()), axis=0) - self.offset
        e_m = master.x - x_l_received
        u_m = -self.k_m * e_m - self.b_m * master.xd
        # The energy the channel's coupling put into its two ports.
        self.energy += (u_m @ master.xd + locked_power) * inp.dt
        assert master.G_x is not None, master.task_error
        torques[master.name] = task_to_joint(master, u_m + master.G_x)
        x_l = np.mean([r.x for r in slaves], axis=0)
        x_d = ch.master_x + self.offset
        x_s = np.concatenate([a.x - b.x for a, b in zip(slaves, slaves[1:])])
        self._signals = {
            "x_m": master.x,
            "x_l": x_l,
            "xd_l": mean_xd,
            "x_d": x_d,
            "e_l": x_l - x_d,
            "s_l": x_l - x_d,
            "x_l_received": x_l_received,
            "e_m": e_m,
            "x_s": x_s,
            "x_s_desired": x_s_d,
            "e_s": x_s - x_s_d,
            "s_s": x_s - x_s_d,
            "delay_forward_s": ch.forward_delay,
            "delay_backward_s": ch.backward_delay,
            "channel_energy_j": self.energy,
        }
        return torques

    def signals(self):
        return self._signals


def run(scene: str, **kw) -> dict:
    sim = coteleop.Simulation(scene, **kw)
    sim.set_controller(DelayedPd())
    return sim.run()


if __name__ == "__main__":
    scenes = sys.argv[1:] or [str(REPO / "scenes/paper_sim.toml"), str(REPO / "scenes/paper_experiment.toml")]
    for scene in scenes:
        s = run(scene)
        keys = ["controller", "sim_time_s", "real_time_factor", "locked_error_rms_m",
                "shape_error_rms_m", "master_error_rms_m", "channel_energy_max_j", "warnings"]
        print(scene)
        print(json.dumps({k: s.get(k) for k in keys}, indent=2))
