"""The cost of driving coteleop from Python, timed side by side with the
Rust loop and with MuJoCo's mj_step on an equivalent plant.

    python python/benchmarks/step_cost.py [--repeats 5] [--duration 20]

from the repository root, after `cargo build --release` (the CLI) and
`pip install ./python`. MuJoCo (`pip install mujoco`) is optional; without
it that row is skipped. Each configuration runs `--repeats` times,
interleaved, and the median is shown. Rows:
- rust: `coteleop run SCENE --no-record`, the summary's wall time of the
  stepping loop per step (the Rust API's loop, no Python);
- python step(1000): `sim.step(1000)` until the run ends, no Python
  controller (the interpreter is released while Rust steps);
- python PD: a joint PD written in Python as the controller, at the
  scene's control rate (1 kHz on the shipped scenes);
- mujoco: `mujoco.mj_step` of tools/mujoco_paper_sim.py's paper_sim plant.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import coteleop

REPO = Path(__file__).resolve().parents[2]


def machine() -> str:
    cpu = platform.processor() or "cpu"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} CPU(s), Python {platform.python_version()}"


def cli() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    exe = target / "release" / "coteleop"
    if not exe.exists():
        sys.exit(f"{exe} not found: run `cargo build --release` first (or set CARGO_TARGET_DIR)")
    return exe


def rust_us(scene: str, duration: float) -> float:
    with tempfile.TemporaryDirectory() as d:
        summary = Path(d) / "s.json"
        subprocess.run([str(cli()), "run", scene, "--no-record", "--duration", str(duration),
                        "--summary", str(summary)], check=True, capture_output=True)
        s = json.loads(summary.read_text())
    return s["wall_time_s"] / s["steps"] * 1e6


def python_step_us(scene: str, duration: float) -> float:
    sim = coteleop.Simulation(scene, set={"sim.duration_s": duration})
    t0 = time.perf_counter()
    while not sim.finished:
        sim.step(1000)
    return (time.perf_counter() - t0) / sim.step_count * 1e6


class JointPd:
    """tau = kp (q0 - q) - kd qd + g(q): the `joint_pd` kind, in Python."""

    needs_task_dynamics = False
    reads_channel = False

    def control(self, inp):
        return {n: 50.0 * (r.q0 - r.q) + 5.0 * (0.0 - r.qd) + r.g for n, r in inp.robots.items()}


def python_pd_us(scene: str, duration: float) -> float:
    sim = coteleop.Simulation(scene, set={"sim.duration_s": duration})
    sim.set_controller(JointPd())
    t0 = time.perf_counter()
    sim.step(sim.total_steps)
    return (time.perf_counter() - t0) / sim.step_count * 1e6


def mujoco_us(duration: float) -> float | None:
    try:
        sys.path.insert(0, str(REPO / "tools"))
        import mujoco_paper_sim as m
    except ImportError:
        return None
    us, *_ = m.time_mujoco("elliptic", int(round(duration * 1000)), 1)
    return us


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("scenes", nargs="*", default=["scenes/paper_sim.toml", "scenes/paper_experiment.toml"])
    args = ap.parse_args()
    print(f"machine: {machine()}; coteleop {coteleop.__version__}; {args.duration:g} s per run, "
          f"median of {args.repeats}, interleaved")
    rows = {}
    for scene in args.scenes:
        path = str(REPO / scene) if not os.path.isabs(scene) else scene
        runs = {"rust": [], "python step(1000)": [], "python PD": []}
        for _ in range(args.repeats):
            runs["rust"].append(rust_us(path, args.duration))
            runs["python step(1000)"].append(python_step_us(path, args.duration))
            runs["python PD"].append(python_pd_us(path, args.duration))
        rows[scene] = {k: statistics.median(v) for k, v in runs.items()}
    mj = [mujoco_us(args.duration) for _ in range(args.repeats)] if "scenes/paper_sim.toml" in args.scenes else []
    print(f"{'scene':28s} {'row':20s} {'us/step':>8s} {'x real':>7s} {'vs rust':>8s}")
    for scene, r in rows.items():
        for k, us in r.items():
            print(f"{scene:28s} {k:20s} {us:8.1f} {1e3 / us:7.1f} {us / r['rust']:8.3f}")
    if mj and all(v is not None for v in mj):
        us = statistics.median(mj)
        base = rows["scenes/paper_sim.toml"]["rust"]
        print(f"{'paper_sim plant':28s} {'mujoco mj_step':20s} {us:8.1f} {1e3 / us:7.1f} {us / base:8.3f}")
    elif "scenes/paper_sim.toml" in args.scenes:
        print("mujoco: not installed (pip install mujoco), row skipped")


if __name__ == "__main__":
    main()
