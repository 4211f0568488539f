"""The paper's Fig. 7 (the locked error e_L) and Fig. 10 (slave 1's joint
torques) from a run of the paper's simulation, with matplotlib, from what
the simulation publishes at each step: ``sim.signals()`` and
``sim.applied``.

    pip install matplotlib
    python python/examples/paper_figures.py [SCENE] [OUT_DIR]

Writes fig07_locked_error.png and fig10_slave1_torques.png into OUT_DIR
(default out/python_figures).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless
import matplotlib.pyplot as plt
import numpy as np

import coteleop

REPO = Path(__file__).resolve().parents[2]


def record(scene: str):
    """Steps the whole run; returns t, e_L (steps x axes), slave 1's
    torques (steps x joints), the axis names, slave 1's name and the
    settle time."""
    sim = coteleop.Simulation(scene)
    assert sim.task is not None, f"{scene} has no master and two slaves"
    slave1 = sim.task.slaves[0]
    axes = sim.state(slave1).axes
    t, e_l, tau = [], [], []
    while not sim.finished:
        # The signals are the control update's at the step's start.
        t.append(sim.time)
        sim.step()
        signals = sim.signals()
        assert signals is not None, "the controller publishes no signals"
        e_l.append(signals["e_l"])
        tau.append(sim.applied[slave1])
    return np.array(t), np.array(e_l), np.array(tau), axes, slave1, sim.settle_s


def main() -> None:
    scene = sys.argv[1] if len(sys.argv) > 1 else str(REPO / "scenes/paper_sim.toml")
    out = Path(sys.argv[2] if len(sys.argv) > 2 else "out/python_figures")
    out.mkdir(parents=True, exist_ok=True)
    t, e_l, tau, axes, slave1, settle_s = record(scene)

    # The whole run on the left; after the settle time, where the
    # summary's RMS is measured, on the right (micrometres).
    after = t >= settle_s
    fig, panels = plt.subplots(len(axes), 2, figsize=(10, 2.2 * len(axes)), squeeze=False)
    for k in range(len(axes)):
        whole, settled = panels[k]
        whole.plot(t, 1e3 * e_l[:, k], lw=0.8)
        whole.set_ylabel(f"e_L,{axes[k]} (mm)")
        settled.plot(t[after], 1e6 * e_l[after, k], lw=0.8, color="C1")
        settled.set_ylabel(f"e_L,{axes[k]} (um), t >= {settle_s:g} s")
        for ax in (whole, settled):
            ax.grid(alpha=0.3)
    for ax in panels[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Fig. 7, locked error e_L = X_L - X_d")
    fig.tight_layout()
    fig.savefig(out / "fig07_locked_error.png", dpi=120)

    fig, ax = plt.subplots(figsize=(7, 3))
    for j in range(tau.shape[1]):
        ax.plot(t, tau[:, j], lw=0.8, label=f"joint {j + 1}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("torque (N m)")
    ax.set_title(f"Fig. 10, slave '{slave1}' torques")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fig10_slave1_torques.png", dpi=120)
    print(f"wrote {out / 'fig07_locked_error.png'} and {out / 'fig10_slave1_torques.png'}")


if __name__ == "__main__":
    main()
