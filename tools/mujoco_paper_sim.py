#!/usr/bin/env python3
"""paper_sim's plant in MuJoCo, timed side by side with `coteleop bench`.

Not part of the Rust build or the tests: it needs MuJoCo's Python package
(`pip install mujoco`) and a built coteleop (`cargo build --release`). Run from
the repository root:

    python3 tools/mujoco_paper_sim.py [--repeats 3]

The MuJoCo model is the physics of scenes/paper_sim.toml only, built to match
coteleop's plant where the two can match:
- three two-link arms of robots/two_link.urdf (0.5 kg, 0.75 m links, the
  URDF inertias, cylinder links, the tip box and the scene's 12 x 8 x 12 cm
  trays) at the scene's base poses and q0, joint limits +-3.14159 rad;
  links collide with the ground and the sponge, not with each other; the
  master touches nothing;
- the 4 x 4 x 4 sponge as 64 point masses (3 slide joints each, a sphere of
  coteleop's node radius) joined by coteleop's 360 springs (edges and face
  diagonals) as spatial tendons with coteleop's per-spring stiffness and
  damping (derived from the scene's 200 N/m and 2 N s/m by SpongeModel);
- ground plane, friction 0.8, gravity -9.81 z, dt 1 ms.
What differs: no teleoperation controller, channel or recording on the
MuJoCo side (its arms hold a squeezing posture with joint position servos and
MuJoCo's gravity compensation), and MuJoCo's contacts are its own soft
constraints solved each step where coteleop's sponge uses penalty contacts.
Explicit Euler is unstable for these tendon dashpots at 1 ms (a node's summed
c/m dt is ~3.8), so MuJoCo runs `implicitfast`; with pyramidal cones the
sponge slips out of the grasp, so elliptic cones are the reference row.
"""
import argparse
import math
import subprocess
import time

import mujoco
import numpy as np

# SpongeModel::new for paper_sim's [sponge] (size 0.1 x 0.1 x 0.11 m, 4^3
# nodes, 0.05 kg, stiffness 200 N/m, damping 2 N s/m): per-spring constants
# and the default node radius (a quarter of the smallest spacing).
SPRING_K = 16.372420768827684
SPRING_C = 0.16372420768827686
NODE_RADIUS = 0.008333333333333333
SPONGE = dict(center=(0.0, 0.0, 0.757), size=(0.1, 0.1, 0.11), res=(4, 4, 4), mass=0.05)
ARMS = [  # name, base xyz, base rpy, tray (size, xyz in the tip frame), touches the world
    ("master", (-1.0218, 0.6, 1.464), (math.pi / 2, 0, 0), None, False),
    ("slave1", (1.0218, 0.0, 1.629), (math.pi / 2, 0, math.pi), ((0.12, 0.08, 0.12), (0, -0.06, 0)), True),
    ("slave2", (-1.0218, 0.0, 1.299), (math.pi / 2, 0, 0), ((0.12, 0.08, 0.12), (0, 0.06, 0)), True),
]
Q0 = (-1.2, 1.2)


def rpy_quat(r, p, y):
    """URDF roll-pitch-yaw (fixed axes x, y, z) as a w, x, y, z quaternion."""
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def arm_xml(name, xyz, rpy, tray, touches):
    # Collision bits: arm 1, ground 2, sponge node 4 (see the ground and nodes).
    geom = f'contype="{1 if touches else 0}" conaffinity="0" friction="0.8" mass="0"'
    tray_xml = ""
    if tray:
        (sx, sy, sz), (px, py, pz) = tray
        tray_xml = f'<geom type="box" size="{sx / 2} {sy / 2} {sz / 2}" pos="{px} {py} {pz}" {geom}/>'
    link = ('<inertial pos="0.375 0 0" mass="0.5" diaginertia="1e-4 0.0234375 0.0234375"/>'
            f'<geom type="cylinder" fromto="0 0 0 0.75 0 0" size="0.02" {geom}/>')
    quat = " ".join(f"{v:.15g}" for v in rpy_quat(*rpy))
    return f"""
  <body name="{name}_base" pos="{xyz[0]} {xyz[1]} {xyz[2]}" quat="{quat}">
    <body name="{name}_link1" gravcomp="1">
      <joint name="{name}_j1" type="hinge" axis="0 0 1" range="-3.14159 3.14159" limited="true"/>
      {link}
      <body name="{name}_link2" pos="0.75 0 0" gravcomp="1">
        <joint name="{name}_j2" type="hinge" axis="0 0 1" range="-3.14159 3.14159" limited="true"/>
        {link}
        <body name="{name}_tip" pos="0.75 0 0">
          <geom type="box" size="0.02 0.025 0.04" {geom}/>
          {tray_xml}
        </body>
      </body>
    </body>
  </body>"""


def lattice():
    """Node positions and springs in coteleop's order (SpongeModel::new)."""
    n, size, c, r = SPONGE["res"], SPONGE["size"], SPONGE["center"], NODE_RADIUS
    span = [size[a] - 2 * r for a in range(3)]
    idx = lambda i, j, k: i + n[0] * (j + n[1] * k)
    pts = [[c[a] - span[a] / 2 + span[a] * (i, j, k)[a] / (n[a] - 1) for a in range(3)]
           for k in range(n[2]) for j in range(n[1]) for i in range(n[0])]
    springs = []
    for k in range(n[2]):
        for j in range(n[1]):
            for i in range(n[0]):
                xi, yj, zk = i + 1 < n[0], j + 1 < n[1], k + 1 < n[2]
                if xi:
                    springs.append((idx(i, j, k), idx(i + 1, j, k)))
                if yj:
                    springs.append((idx(i, j, k), idx(i, j + 1, k)))
                if zk:
                    springs.append((idx(i, j, k), idx(i, j, k + 1)))
                if xi and yj:
                    springs += [(idx(i, j, k), idx(i + 1, j + 1, k)), (idx(i + 1, j, k), idx(i, j + 1, k))]
                if xi and zk:
                    springs += [(idx(i, j, k), idx(i + 1, j, k + 1)), (idx(i + 1, j, k), idx(i, j, k + 1))]
                if yj and zk:
                    springs += [(idx(i, j, k), idx(i, j + 1, k + 1)), (idx(i, j + 1, k), idx(i, j, k + 1))]
    return pts, springs


def model_xml(cone):
    pts, springs = lattice()
    m = SPONGE["mass"] / len(pts)
    nodes = "".join(f"""
  <body name="node{v}" pos="{p[0]:.12g} {p[1]:.12g} {p[2]:.12g}">
    <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0"/><joint type="slide" axis="0 0 1"/>
    <geom type="sphere" size="{NODE_RADIUS}" mass="{m}" contype="4" conaffinity="1" friction="0.8"/>
    <site name="s{v}"/>
  </body>""" for v, p in enumerate(pts))
    tendons = "".join(
        f'  <spatial stiffness="{SPRING_K}" damping="{SPRING_C}" springlength="{math.dist(pts[a], pts[b]):.12g}">'
        f'<site site="s{a}"/><site site="s{b}"/></spatial>\n' for a, b in springs)
    servos = "".join(f'  <position joint="{a[0]}_j{j}" kp="400" kv="20"/>\n' for a in ARMS for j in (1, 2))
    return f"""<mujoco model="paper_sim">
<compiler angle="radian"/>
<option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast" solver="Newton" cone="{cone}"/>
<worldbody>
  <geom type="plane" size="50 50 0.1" contype="2" conaffinity="5" friction="0.8"/>
  {''.join(arm_xml(*a) for a in ARMS)}
  {nodes}
</worldbody>
<tendon>
{tendons}</tendon>
<actuator>
{servos}</actuator>
</mujoco>""", len(springs)


def squeeze_posture():
    """Joint targets: every arm at q0, slave1's tip 3 cm lower (X_S 0.33 ->
    0.30 m as the scene's shape controller does), by two-link IK."""
    q = [list(Q0) for _ in ARMS]
    x, y = 1.0218, -0.699 - 0.03  # slave1's tip in its base frame
    l = 0.75
    q2 = math.acos((x * x + y * y - 2 * l * l) / (2 * l * l))
    q1 = math.atan2(y, x) - math.atan2(l * math.sin(q2), l + l * math.cos(q2))
    q[1] = [q1, q2]
    return [v for arm in q for v in arm]


def time_mujoco(cone, steps, repeats):
    xml, nsprings = model_xml(cone)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for a, (q1, q2) in zip(ARMS, [Q0] * len(ARMS)):
        data.qpos[model.joint(f"{a[0]}_j1").qposadr[0]] = q1
        data.qpos[model.joint(f"{a[0]}_j2").qposadr[0]] = q2
    data.ctrl[:] = squeeze_posture()
    nodes = [model.body(f"node{v}").id for v in range(math.prod(SPONGE["res"]))]
    mujoco.mj_step(model, data, nstep=2000)  # 2 s: close the grasp
    z0, ncon0 = np.mean(data.xpos[nodes, 2]), data.ncon
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=steps)
        walls.append((time.perf_counter() - t0) / steps * 1e6)
    held = abs(np.mean(data.xpos[nodes, 2]) - z0) < 0.02
    return sorted(walls)[len(walls) // 2], model.nv, nsprings, ncon0, data.ncon, held


def time_coteleop(repeats):
    out = subprocess.run(["./target/release/coteleop", "bench", "scenes/paper_sim.toml",
                          "--repeats", str(repeats)], check=True, capture_output=True, text=True).stdout
    rows = {}
    # The closed-loop table only: it ends at the first blank line (the
    # recording-size table after it has paper_sim rows too).
    for line in out.split("\n\n")[0].splitlines():
        if line.startswith("paper_sim"):
            label, rest = line.split("  ", 1)
            rows[label.strip()] = float(rest.split()[0])
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=20000, help="MuJoCo steps per repeat (20 s, the scene's duration)")
    args = ap.parse_args()
    print(f"MuJoCo {mujoco.__version__}, {args.steps} steps per repeat, median of {args.repeats}")
    ours = time_coteleop(args.repeats)
    for cone in ["elliptic", "pyramidal"]:
        us, nv, ns, c0, c1, held = time_mujoco(cone, args.steps, args.repeats)
        print(f"mujoco implicitfast/Newton/{cone:9s} nv {nv} springs {ns} contacts {c0}->{c1} "
              f"grasp {'held' if held else 'lost'}: {us:6.1f} us/step ({1e3 / us:5.1f}x real)")
        for label, v in ours.items():
            print(f"    coteleop {label:20s} {v:6.1f} us/step: {us / v:4.2f}x faster than this row")


if __name__ == "__main__":
    main()
