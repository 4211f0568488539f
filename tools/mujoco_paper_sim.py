#!/usr/bin/env python3
"""paper_sim's plant in MuJoCo, timed side by side with `coteleop bench`.

Not part of the Rust build or the tests: it needs MuJoCo's Python package
(`pip install mujoco`, written against 4.2.0) and a built coteleop (`cargo
build --release`). Run from the repository root:

    python3 tools/mujoco_paper_sim.py [--repeats 3] [--steps 20000]

The MuJoCo model is the physics of scenes/paper_sim.toml only, built to match
coteleop's plant where the two can match. The sponge, the arms' base poses,
q0 and trays, and X_S^d are read from the scene file; the links are
two_link.urdf's (LINK_LENGTH below):
- three two-link arms of robots/two_link.urdf (0.5 kg, 0.75 m links, the
  URDF inertias, cylinder links, the tip box and the scene's 12 x 8 x 12 cm
  trays) at the scene's base poses and q0, joint limits +-3.14159 rad;
  links collide with the ground and the sponge, not with each other; the
  master touches nothing;
- the 4 x 4 x 4 sponge as 64 point masses (3 slide joints each, a sphere of
  coteleop's node radius, a quarter of the smallest size / (n - 1), nodes
  spanning size - 2 radius as in SpongeModel::new) joined by coteleop's 360
  springs (edges and face diagonals) as spatial tendons with coteleop's
  per-spring stiffness and damping (derived from the scene's 200 N/m and
  2 N s/m as SpongeModel does, by the lattice's static solve, here in
  numpy);
- ground plane, friction 0.8, gravity -9.81 z, dt 1 ms.

The grasp. The arms hold a squeezing posture with stiff joint position servos
(kp 2e4 N m/rad, kv 200 N m s/rad) and MuJoCo's gravity compensation: every
arm at q0, slave1's tip 3 cm lower (X_S 0.33 -> 0.30 m, as the scene's shape
controller does; its HOSMC holds X_S to within a micrometre, these servos to
0.4 mm under the grasp load). The trays' faces are then 100.4 mm apart and
the 0.11 m sponge is squeezed between them: 16 node contacts on each tray,
normal forces about 1.4 N (upper) and 1.9 N (lower, which also carries the
sponge's 0.49 N), compression (rest distance of the two grasp faces' node
planes minus the current one, as SpongeShape::compression_m) about 8.6 mm
(pyramidal 8.9 mm), held against gravity by friction 0.8. coteleop, for
comparison (printed by the script): 9.0 mm after 2 s, grasp forces 1.48 and
1.97 N RMS. Contacts use solref 0.01 1 (MuJoCo's default is 0.02 1, with
which the compression is 7.0 mm) so that nodes sink up to about 0.65 mm into
a tray, close to coteleop's penalty contacts (0.54 mm over the first 2 s).

After a 2 s settle the state is saved. The plant is first run over the timed
window (--steps) from that state untimed, in 50-step chunks, checking the
grasp every 50 ms: at least 12 node contacts on each tray, compression 5 to
15 mm, centroid within 5 mm of its start, no MuJoCo instability warning. A
variant that does not hold is reported without a timing and the script exits
1 (after the other variants). Each timed repeat restores the saved state and
times one mj_step(nstep=--steps) call (MuJoCo's own C loop; nothing else is
timed), wall clock and process CPU time, median of the repeats; MuJoCo is
deterministic, so each repeat runs the trajectory that was checked (the
script verifies the end states agree). `coteleop bench` runs in the same
invocation before and after the MuJoCo rows (its own median of --repeats
each time), and `coteleop run` (2 s and the scene's 20 s, unrecorded) for
coteleop's own grasp state; the ratios are MuJoCo's time over the mean of
the two coteleop runs: wall over wall, CPU over CPU, and MuJoCo's wall over
coteleop's plant phases (rapier + sponge) alone.

Solver settings, and why (MuJoCo 4.2.0):
- integrator `discrete`. Each node is its own kinematic tree, so every spring
  tendon spans two trees; since 4.2.0 `implicit` and `implicitfast` integrate
  such cross-tree tendon damping explicitly (changelog 4.2.0, bug fix 42),
  and these dashpots are explicitly unstable at 1 ms (a node's summed c/m dt
  is ~3.8). The lattice then diverged within 0.15 s, MuJoCo reset the state
  to qpos0 (arms straight, sponge in mid-air) on the bad acceleration and
  did so again every few tenths of a second: that, not the geometry (the
  trays, node radius and lattice were already right), was why the earlier
  `implicitfast` model had no contacts after its settle, and why its
  pyramidal row "went unstable". `discrete` folds tendon damping and
  stiffness and the servo gains into the solver's metric, so the lattice is
  stable at 1 ms with either cone.
- primal noslip (flag primalnoslip, 3 passes) on the rows that must hold
  without creep. MuJoCo's soft friction lets a held body creep: without it
  the sponge slides about 10 mm per 20 s along x (elliptic; pyramidal 26 mm,
  losing up to 4 node contacts per tray), pushed by the upper tray's 2.3
  degree tilt (slave1's forearm after the 3 cm IK move), where coteleop's
  stick-slip friction holds; impratio 10 still leaves 1 mm per 20 s. The
  default dual noslip pass drops the sponge under `discrete` (its dual
  matrix leaves out the tendon coupling, which MuJoCo's documentation warns
  about), so it is not used.
- one row without noslip, elliptic, impratio 100: soft friction made stiff
  enough that the creep is about 0.1 mm per 20 s, at the cost of plain soft
  friction: the cheapest MuJoCo setting found that holds.
Elliptic cones, Newton (MuJoCo's default solver) and primal noslip are the
reference row; CG and pyramidal cones are listed too.

What still differs: no teleoperation controller, channel, operator or
recording on the MuJoCo side, so its grasp is static (coteleop's operator
moves the grasped sponge about 9 cm in x and 4 cm in z over the 20 s, and
its contacts slide and re-anchor); MuJoCo's contacts are soft constraints
solved each step (iterative Newton or CG plus noslip passes) where
coteleop's are penalty forces with anchored friction; coteleop's timings are
its whole closed loop (the `rapier` and `sponge` phases are its plant and
are shown separately).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import tomllib

import mujoco
import numpy as np

SCENE = "scenes/paper_sim.toml"
# robots/two_link.urdf's links (each 0.5 kg, 0.75 m, inertia about its
# centre 1e-4 and m l^2 / 12).
LINK_LENGTH = 0.75


def load_scene(path=SCENE):
    """The sponge and the arms of the scene, as the MuJoCo model needs them."""
    with open(path, "rb") as f:
        scene = tomllib.load(f)
    sp = scene["sponge"]
    if sp.get("grasp_axis", "z") != "z" or "node_radius_m" in sp or "contact_stiffness_n_per_m" in sp:
        sys.exit(f"{path}: [sponge]: this model is written for grasp_axis = \"z\" and the default "
                 "node radius and contact stiffness")
    sponge = dict(center=tuple(sp.get("xyz", (0.0, 0.0, 0.0))), size=tuple(sp["size_m"]),
                  res=tuple(sp["resolution"]), mass=sp["mass_kg"], stiffness=sp["stiffness_n_per_m"],
                  damping=sp["damping_n_s_per_m"])
    # name, base xyz, base rpy, q0, tray (size, xyz in the tip frame), touches the world
    arms = [(name, tuple(r["base_xyz"]), tuple(r["base_rpy"]), tuple(r["q0"]),
             (tuple(r["pad"]["size_m"]), tuple(r["pad"]["xyz"])) if "pad" in r else None,
             r["role"] == "slave")
            for name, r in scene["robots"].items()]
    # X_S^d = [x, z] of slave1's tip over slave2's (task axes xz).
    return sponge, arms, scene["control"]["cooperative"]["x_s_desired"][1]


SPONGE, ARMS, X_S_DESIRED_Z = load_scene()
# SpongeModel's default node radius: a quarter of the smallest spacing.
NODE_RADIUS = 0.25 * min(s / (m - 1) for s, m in zip(SPONGE["size"], SPONGE["res"]))
SERVO_KP, SERVO_KV = 2e4, 200.0
CONTACT_SOLREF = "0.01 1"
SETTLE_STEPS = 2000
CHECK_EVERY = 50
# The grasp holds when, all through the timed window:
MIN_TRAY_CONTACTS = 12  # node contacts on each tray (a grasp face has 16 nodes)
COMPRESSION_RANGE = (0.005, 0.015)  # m
MAX_CENTROID_SHIFT = 0.005  # m, from the window's start
WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_CONTACTFULL", "mjWARN_CNSTRFULL")
# label, cone, solver, primal noslip passes, impratio; the first is the reference.
VARIANTS = [
    ("elliptic Newton noslip", "elliptic", "Newton", 3, 1),
    ("elliptic CG noslip", "elliptic", "CG", 3, 1),
    ("pyramidal Newton noslip", "pyramidal", "Newton", 3, 1),
    ("pyramidal CG noslip", "pyramidal", "CG", 3, 1),
    ("elliptic CG impratio 100", "elliptic", "CG", 0, 100),
]


def rpy_quat(r, p, y):
    """URDF roll-pitch-yaw (fixed axes x, y, z) as a w, x, y, z quaternion."""
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def arm_xml(name, xyz, rpy, q0, tray, touches):
    # Collision bits: arm 1, ground 2, sponge node 4 (see the ground and nodes).
    geom = f'contype="{1 if touches else 0}" conaffinity="0" friction="0.8" mass="0"'
    tray_xml = ""
    if tray:
        (sx, sy, sz), (px, py, pz) = tray
        tray_xml = (f'<geom name="{name}_tray" type="box" size="{sx / 2} {sy / 2} {sz / 2}" '
                    f'pos="{px} {py} {pz}" {geom}/>')
    l = LINK_LENGTH
    link = (f'<inertial pos="{l / 2} 0 0" mass="0.5" diaginertia="1e-4 {0.5 * l * l / 12} {0.5 * l * l / 12}"/>'
            f'<geom type="cylinder" fromto="0 0 0 {l} 0 0" size="0.02" {geom}/>')
    quat = " ".join(f"{v:.15g}" for v in rpy_quat(*rpy))
    return f"""
  <body name="{name}_base" pos="{xyz[0]} {xyz[1]} {xyz[2]}" quat="{quat}">
    <body name="{name}_link1" gravcomp="1">
      <joint name="{name}_j1" type="hinge" axis="0 0 1" range="-3.14159 3.14159" limited="true"/>
      {link}
      <body name="{name}_link2" pos="{l} 0 0" gravcomp="1">
        <joint name="{name}_j2" type="hinge" axis="0 0 1" range="-3.14159 3.14159" limited="true"/>
        {link}
        <body name="{name}_tip" pos="{l} 0 0">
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


def grasp_faces():
    """Node indices of the grasp faces (z is the grasp axis): k = 0 and k = n - 1."""
    nx, ny, nz = SPONGE["res"]
    return list(range(nx * ny)), list(range(nx * ny * (nz - 1), nx * ny * nz))


def spring_constants():
    """SpongeModel's per-spring stiffness and damping, N/m and N s/m: the
    scene's values over K1, the lattice's stiffness between frictionless
    plates for k = 1 (static_stiffness, here a direct solve)."""
    pts, springs = lattice()
    pts = np.array(pts)
    n = len(pts)
    K = np.zeros((3 * n, 3 * n))
    for a, b in springs:
        u = (pts[b] - pts[a]) / np.linalg.norm(pts[b] - pts[a])
        B = np.outer(u, u)
        for i, j, s in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            K[3 * i:3 * i + 3, 3 * j:3 * j + 3] += s * B
    minus, plus = grasp_faces()
    fixed = np.zeros(3 * n, bool)
    u = np.zeros(3 * n)
    fixed[[3 * v + 2 for v in minus + plus]] = True
    u[[3 * v + 2 for v in plus]] = -1.0
    free = ~fixed
    u[free] = np.linalg.solve(K[np.ix_(free, free)] + 1e-9 * np.eye(free.sum()), -K[np.ix_(free, fixed)] @ u[fixed])
    k1 = abs((K @ u)[[3 * v + 2 for v in plus]].sum())
    return SPONGE["stiffness"] / k1, SPONGE["damping"] / k1


def model_xml(cone, solver, noslip, impratio):
    pts, springs = lattice()
    spring_k, spring_c = spring_constants()
    m = SPONGE["mass"] / len(pts)
    nodes = "".join(f"""
  <body name="node{v}" pos="{p[0]:.12g} {p[1]:.12g} {p[2]:.12g}">
    <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0"/><joint type="slide" axis="0 0 1"/>
    <geom type="sphere" size="{NODE_RADIUS}" mass="{m}" contype="4" conaffinity="1" friction="0.8"/>
    <site name="s{v}"/>
  </body>""" for v, p in enumerate(pts))
    tendons = "".join(
        f'  <spatial stiffness="{spring_k}" damping="{spring_c}" springlength="{math.dist(pts[a], pts[b]):.12g}">'
        f'<site site="s{a}"/><site site="s{b}"/></spatial>\n' for a, b in springs)
    servos = "".join(f'  <position joint="{a[0]}_j{j}" kp="{SERVO_KP}" kv="{SERVO_KV}"/>\n'
                     for a in ARMS for j in (1, 2))
    flag = '<flag primalnoslip="enable"/>' if noslip else ""
    return f"""<mujoco model="paper_sim">
<compiler angle="radian"/>
<option timestep="0.001" gravity="0 0 -9.81" integrator="discrete" solver="{solver}" cone="{cone}"
        impratio="{impratio}" noslip_iterations="{noslip}">{flag}</option>
<default><geom solref="{CONTACT_SOLREF}"/></default>
<worldbody>
  <geom name="ground" type="plane" size="50 50 0.1" contype="2" conaffinity="5" friction="0.8"/>
  {''.join(arm_xml(*a) for a in ARMS)}
  {nodes}
</worldbody>
<tendon>
{tendons}</tendon>
<actuator>
{servos}</actuator>
</mujoco>""", len(springs)


def tip_in_base(q):
    """The two-link arm's tip in its base frame (its plane is the base's x-y)."""
    l, (q1, q2) = LINK_LENGTH, q
    return np.array([l * (math.cos(q1) + math.cos(q1 + q2)), l * (math.sin(q1) + math.sin(q1 + q2)), 0.0])


def base_rotation(rpy):
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.array(rpy_quat(*rpy)))
    return mat.reshape(3, 3)


def squeeze_posture():
    """Joint targets: every arm at q0, slave1's tip lowered from X_S(0) to
    X_S^d (as the scene's shape controller does), by two-link IK."""
    slaves = [a for a in ARMS if a[5]]
    (_, xyz1, rpy1, q01, _, _), (_, xyz2, rpy2, q02, _, _) = slaves
    tip = lambda xyz, rpy, q: np.array(xyz) + base_rotation(rpy) @ tip_in_base(q)
    lower = (tip(xyz1, rpy1, q01) - tip(xyz2, rpy2, q02))[2] - X_S_DESIRED_Z
    x, y, _ = tip_in_base(q01) - base_rotation(rpy1).T @ np.array([0.0, 0.0, lower])
    l = LINK_LENGTH
    q2 = math.acos((x * x + y * y - 2 * l * l) / (2 * l * l))
    q1 = math.atan2(y, x) - math.atan2(l * math.sin(q2), l + l * math.cos(q2))
    return [v for a in ARMS for v in ((q1, q2) if a is slaves[0] else a[3])]


class Grasp:
    """What the plant's state says about the grasp."""

    def __init__(self, model):
        self.model = model
        self.nodes = np.array([model.body(f"node{v}").id for v in range(math.prod(SPONGE["res"]))])
        minus, plus = grasp_faces()
        self.minus, self.plus = self.nodes[minus], self.nodes[plus]
        self.node_geoms = {model.body_geomadr[b] for b in self.nodes}
        self.trays = [model.geom(f"{a[0]}_tray").id for a in ARMS if a[4]]  # upper (slave1), lower
        self.tray_half = [a[4][0][1] / 2 for a in ARMS if a[4]]  # half thickness along the tip's y
        self.rest_thickness = SPONGE["size"][2] - 2 * NODE_RADIUS
        self.force = np.zeros(6)

    def state(self, data):
        tray_contacts, tray_force, other = [0] * len(self.trays), [0.0] * len(self.trays), 0
        depth = 0.0
        for i in range(data.ncon):
            g1, g2 = data.contact.geom1[i], data.contact.geom2[i]
            if g1 not in self.node_geoms and g2 not in self.node_geoms:
                other += 1
                continue
            touched = g2 if g1 in self.node_geoms else g1
            if touched in self.trays:
                t = self.trays.index(touched)
                mujoco.mj_contactForce(self.model, data, i, self.force)
                tray_contacts[t] += 1
                tray_force[t] += self.force[0]
                depth = max(depth, -data.contact.dist[i])
            else:
                other += 1
        span = data.xpos[self.plus].mean(0) - data.xpos[self.minus].mean(0)
        # The trays' faces: the tip's y is the world's z on both slaves.
        (up, low), (hu, hl) = self.trays, self.tray_half
        gap = (data.geom_xpos[up] - data.geom_xmat[up].reshape(3, 3)[:, 1] * hu
               - data.geom_xpos[low] - data.geom_xmat[low].reshape(3, 3)[:, 1] * hl)[2]
        warnings = {w: data.warning[getattr(mujoco.mjtWarning, w)].number for w in WARNINGS}
        return dict(ncon=data.ncon, tray_contacts=tray_contacts, tray_force=tray_force, other=other,
                    depth=depth, gap=gap,
                    compression=self.rest_thickness - np.linalg.norm(span),
                    centroid=data.xpos[self.nodes].mean(0).copy(),
                    warnings={w: n for w, n in warnings.items() if n})


def describe(s):
    c = s["centroid"]
    return (f"contacts {s['ncon']} (node-tray {s['tray_contacts'][0]} + {s['tray_contacts'][1]}, other {s['other']}), "
            f"tray normal forces {s['tray_force'][0]:.2f} / {s['tray_force'][1]:.2f} N, "
            f"tray gap {s['gap'] * 1e3:.2f} mm, deepest node {s['depth'] * 1e3:.2f} mm, "
            f"compression {s['compression'] * 1e3:.2f} mm, centroid ({c[0] * 1e3:.2f}, {c[1] * 1e3:.2f}, "
            f"{c[2] * 1e3:.2f}) mm" + (f", warnings {s['warnings']}" if s["warnings"] else ""))


def verify_window(model, data, grasp, steps):
    """Runs the window untimed in chunks and checks the grasp all through it;
    returns the start and end states, what failed (empty when it held) and
    the end qpos."""
    start = grasp.state(data)
    worst = dict(contacts=min(start["tray_contacts"]), cmin=start["compression"], cmax=start["compression"], shift=0.0)
    failed = set()
    done = 0
    while done < steps:
        n = min(CHECK_EVERY, steps - done)
        mujoco.mj_step(model, data, nstep=n)
        done += n
        s = grasp.state(data)
        worst["contacts"] = min(worst["contacts"], *s["tray_contacts"])
        worst["cmin"] = min(worst["cmin"], s["compression"])
        worst["cmax"] = max(worst["cmax"], s["compression"])
        worst["shift"] = max(worst["shift"], float(np.linalg.norm(s["centroid"] - start["centroid"])))
        if s["warnings"]:
            failed.add(f"MuJoCo warnings {s['warnings']} at t = {data.time:.3f} s")
            break
    if worst["contacts"] < MIN_TRAY_CONTACTS:
        failed.add(f"a tray held only {worst['contacts']} node contacts (< {MIN_TRAY_CONTACTS})")
    if not COMPRESSION_RANGE[0] <= worst["cmin"] <= worst["cmax"] <= COMPRESSION_RANGE[1]:
        failed.add(f"compression left {COMPRESSION_RANGE[0] * 1e3:.0f}-{COMPRESSION_RANGE[1] * 1e3:.0f} mm "
                   f"({worst['cmin'] * 1e3:.2f}-{worst['cmax'] * 1e3:.2f} mm)")
    if worst["shift"] > MAX_CENTROID_SHIFT:
        failed.add(f"the centroid moved {worst['shift'] * 1e3:.2f} mm (> {MAX_CENTROID_SHIFT * 1e3:.0f} mm)")
    return start, grasp.state(data), worst, sorted(failed), data.qpos.copy()


def time_mujoco(variant, steps, repeats):
    label, cone, solver, noslip, impratio = variant
    xml, nsprings = model_xml(cone, solver, noslip, impratio)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for a in ARMS:
        q1, q2 = a[3]
        data.qpos[model.joint(f"{a[0]}_j1").qposadr[0]] = q1
        data.qpos[model.joint(f"{a[0]}_j2").qposadr[0]] = q2
    data.ctrl[:] = squeeze_posture()
    grasp = Grasp(model)
    mujoco.mj_step(model, data, nstep=SETTLE_STEPS)  # 2 s: close the grasp
    saved = mujoco.MjData(model)
    mujoco.mj_copyData(saved, model, data)
    start, end, worst, failed, qpos_end = verify_window(model, data, grasp, steps)
    row = dict(label=label, nv=model.nv, nsprings=nsprings, start=start, end=end, worst=worst, failed=failed)
    if failed:
        return row
    walls, cpus = [], []
    for _ in range(repeats):
        mujoco.mj_copyData(data, model, saved)
        t0, c0 = time.perf_counter(), time.process_time()
        mujoco.mj_step(model, data, nstep=steps)
        t1, c1 = time.perf_counter(), time.process_time()
        walls.append((t1 - t0) / steps * 1e6)
        cpus.append((c1 - c0) / steps * 1e6)
        row["same_end"] = row.get("same_end", True) and np.array_equal(data.qpos, qpos_end)
    row.update(wall=sorted(walls)[len(walls) // 2], cpu=sorted(cpus)[len(cpus) // 2], walls=walls)
    return row


def default_coteleop():
    """The release binary of the cargo target folder in use."""
    target = os.environ.get("CARGO_TARGET_DIR") or "target"
    return os.path.join(target, "release", "coteleop")


def time_coteleop(coteleop, repeats):
    out = subprocess.run([coteleop, "bench", "scenes/paper_sim.toml",
                          "--repeats", str(repeats)], check=True, capture_output=True, text=True).stdout
    rows = {}
    # The closed-loop table only: it ends at the first blank line (the
    # recording-size table after it has paper_sim rows too). Its columns:
    # us/step, x real, cpu us, p99 us | sense model chan ctrl act rapier
    # sponge metric record | locked shape | ripple grasp.
    table = out.split("\n\n")[0].splitlines()
    header = next((h for h in table if h.startswith("scenario")), "")
    phases = "rapier sponge metric record" in header and "cpu us" in header
    for line in table:
        if line.startswith("paper_sim"):
            label, rest = line.split("  ", 1)
            v = [float(t) for t in rest.split() if t != "|"]
            row = dict(wall=v[0])
            if phases and len(v) >= 13:
                row.update(cpu=v[2], plant=v[9] + v[10])
            rows[label.strip()] = row
    return rows, out.splitlines()[0] if out.startswith("machine") else ""


def coteleop_grasp(coteleop):
    """coteleop's own sponge state over the scene (one unrecorded run)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "summary.json")
        got = {}
        for duration in (2.0, None):
            cmd = [coteleop, "run", "scenes/paper_sim.toml", "--no-record", "--summary", path]
            if duration:
                cmd += ["--duration", str(duration)]
            subprocess.run(cmd, check=True, capture_output=True, text=True)
            with open(path) as f:
                got[duration] = json.load(f)
    s2, s = got[2.0], got[None]
    rms = {k: v["rms"] for k, v in (s.get("grasp_force_ripple") or {}).items()}
    c2, c = s2["sponge_centroid_final_m"], s["sponge_centroid_final_m"]
    return (f"coteleop run: compression {s2['sponge_compression_final_m'] * 1e3:.2f} mm at 2 s, "
            f"{s['sponge_compression_final_m'] * 1e3:.2f} mm at the end; centroid z {c2[2] * 1e3:.1f} -> "
            f"{c[2] * 1e3:.1f} mm, x {c2[0] * 1e3:.1f} -> {c[0] * 1e3:.1f} mm; grasp force RMS "
            + ", ".join(f"{k} {v:.2f} N" for k, v in rms.items())
            + f"; deepest node penetration {s['max_penetration_m'] * 1e3:.2f} mm")


def print_coteleop(title, ours):
    print(title)
    for label, r in ours.items():
        extra = f", cpu {r['cpu']:6.1f}, plant phases (rapier + sponge) {r['plant']:5.1f}" if "cpu" in r else ""
        print(f"    {label:20s} wall {r['wall']:6.1f}{extra} us/step")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=20000, help="MuJoCo steps per repeat (20 s, the scene's duration)")
    ap.add_argument("--coteleop", default=default_coteleop(),
                    help="the coteleop binary (default: $CARGO_TARGET_DIR or ./target, then release/coteleop)")
    args = ap.parse_args()
    if not os.path.isfile(args.coteleop):
        ap.error(f"--coteleop {args.coteleop}: no such binary; build it with cargo build --release, "
                 "or give its path")
    print(f"MuJoCo {mujoco.__version__}, {args.steps} steps per repeat, median of {args.repeats}; "
          f"{os.cpu_count()} CPUs: timings on a shared machine are noisy")
    before, machine = time_coteleop(args.coteleop, args.repeats)
    print_coteleop(f"coteleop bench scenes/paper_sim.toml --repeats {args.repeats}, before MuJoCo ({machine}):", before)
    try:
        print("    " + coteleop_grasp(args.coteleop))
    except (subprocess.CalledProcessError, KeyError, TypeError, ValueError) as e:
        print(f"    coteleop run: its sponge state is unavailable ({e!r})")
    rows, refused = [], []
    for variant in VARIANTS:
        r = time_mujoco(variant, args.steps, args.repeats)
        w = r["worst"]
        print(f"mujoco discrete/{r['label']}{' (reference)' if variant is VARIANTS[0] else ''}: "
              f"nv {r['nv']}, springs {r['nsprings']}")
        print(f"    window start: {describe(r['start'])}")
        print(f"    window end:   {describe(r['end'])}")
        print(f"    through the window: fewest node contacts on a tray {w['contacts']}, compression "
              f"{w['cmin'] * 1e3:.2f}-{w['cmax'] * 1e3:.2f} mm, centroid moved up to {w['shift'] * 1e3:.2f} mm: "
              + ("NOT HELD: " + "; ".join(r["failed"]) if r["failed"] else "held"))
        if r["failed"]:
            refused.append(r["label"])
            print("    no timing: the plant does not hold the sponge")
            continue
        print(f"    mj_step wall {r['wall']:6.1f} us/step ({1e3 / r['wall']:5.1f}x real), cpu {r['cpu']:6.1f} us/step"
              f"  (repeats: {', '.join(f'{v:.1f}' for v in r['walls'])}); every repeat ended "
              + ("exactly where the checked run did" if r["same_end"] else "AWAY from the checked run's end state"))
        rows.append(r)
    # coteleop again, so that its numbers bracket MuJoCo's: the ratios use
    # the mean of the two runs.
    after, _ = time_coteleop(args.coteleop, args.repeats)
    print_coteleop(f"coteleop bench scenes/paper_sim.toml --repeats {args.repeats}, after MuJoCo:", after)
    ours = {label: {k: (v + after[label][k]) / 2 for k, v in r.items() if k in after.get(label, {})}
            for label, r in before.items()}
    print("MuJoCo mj_step over coteleop (mean of its two runs), times slower:")
    for r in rows:
        for label, v in ours.items():
            line = f"    {r['label']:26s} / {label:20s} wall {r['wall'] / v['wall']:5.2f}x"
            if "cpu" in v:
                line += (f", cpu {r['cpu'] / v['cpu']:5.2f}x, "
                         f"wall over coteleop's plant phases {r['wall'] / v['plant']:5.2f}x")
            print(line)
    if refused:
        print(f"refused to time {', '.join(refused)}: the sponge was not held", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
