#!/usr/bin/env python3
"""coteleop's model kernels against MuJoCo's, on any URDF.

Not part of the Rust build or the tests: it needs MuJoCo's Python package
(`pip install mujoco`) and a built coteleop (`cargo build --release`). Run from
the repository root:

    python3 tools/mujoco_model_check.py robots/two_link.urdf robots/ur_like.urdf ...

For random states (q, qdot) it compares what `coteleop inspect --json` prints
with MuJoCo's own computation for the same URDF: the mass matrix M(q)
(mj_fullM), the bias C(q, qdot) qdot + g(q) (qfrc_bias; coteleop's `bias` and
its Coriolis matrix times qdot plus `gravity`), g(q) (qfrc_bias at qdot = 0),
the end effector's position, rotation and 6 x n Jacobian (mj_jacBody, linear
rows first). MuJoCo loads the URDF with `inertiafromgeom="false"` (URDF
semantics: a link without <inertial> has no mass; MuJoCo's default would give
its geoms a density of 1000; the geometry is dropped, it plays no part here) and `fusestatic="false"` (so fixed-joint links
such as the end effector stay bodies) and `balanceinertia="true"` (MuJoCo
refuses placeholder inertias that break the triangle inequality; coteleop
accepts them only on links fixed to the root, where no dynamics use them);
a URDF where that changed a link coteleop uses is marked as not the same
model and does not count against --tol; principal moments below 1e-12 (a thin rod's zero moment, which MuJoCo
refuses) are raised to it. Joints are matched by name; MuJoCo's
joints off coteleop's chain are held at their reference position and at rest,
as coteleop holds them, and the chain's block is compared. It prints the largest difference of each
quantity and exits 1 if any exceeds --tol.
"""
import argparse
import json
import os
import re
import subprocess
import sys

import mujoco
import numpy as np


# MuJoCo refuses inertias with a principal moment <= 0 (a thin rod's zero
# moment, a placeholder on a base link); coteleop accepts a zero one. They get
# this floor, far below --tol in every compared quantity.
INERTIA_FLOOR = 1e-12


def positive_inertia(match):
    attrs = dict(re.findall(r'(\w+)="([^"]*)"', match.group(0)))
    i = {k: float(attrs.get(k, 0.0)) for k in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]}
    t = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]])
    low = np.linalg.eigvalsh(t).min()
    if low >= INERTIA_FLOOR:
        return match.group(0)
    t = t + np.eye(3) * (INERTIA_FLOOR - low)
    return (f'<inertia ixx="{float(t[0, 0])!r}" ixy="{float(t[0, 1])!r}" ixz="{float(t[0, 2])!r}" '
            f'iyy="{float(t[1, 1])!r}" iyz="{float(t[1, 2])!r}" izz="{float(t[2, 2])!r}"/>')


def load_mujoco(urdf):
    text = open(urdf).read()
    here = os.path.dirname(os.path.abspath(urdf))
    compiler = (f'<mujoco><compiler inertiafromgeom="false" fusestatic="false" balanceinertia="true" '
                f'discardvisual="true" strippath="false" meshdir="{here}"/></mujoco>')
    text = re.sub(r"(<robot[^>]*>)", lambda m: m.group(1) + compiler, text, count=1)
    # Geometry plays no part in M, C, g, J (masses come from <inertial>), and
    # MuJoCo resolves neither package:// mesh URIs nor COLLADA: drop it.
    text = re.sub(r"<(collision|visual)\b.*?</\1>", "", text, flags=re.S)
    text = re.sub(r"<(collision|visual)\b[^>]*/>", "", text)
    text = re.sub(r"<inertia\b[^>]*/>", positive_inertia, text)
    # Written beside the original, as MuJoCo resolves paths against it.
    path = os.path.join(here, f".mujoco_model_check_{os.getpid()}.urdf")
    with open(path, "w") as f:
        f.write(text)
    try:
        return mujoco.MjModel.from_xml_path(path)
    finally:
        os.remove(path)


def inspect(urdf, q=(), qd=()):
    """`coteleop inspect --json` at (q, qd) (its default state if empty): the
    parsed values and the warnings it printed."""
    arg = lambda v: ",".join(repr(float(x)) for x in v)
    cmd = ["./target/release/coteleop", "inspect", urdf, "--json"]
    if len(q):
        cmd += ["--q", arg(q), "--qd", arg(qd)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout), out.stderr


def check(urdf, states, rng):
    m = load_mujoco(urdf)
    m.opt.gravity[:] = (0.0, 0.0, -9.81)  # coteleop inspect's default
    d = mujoco.MjData(m)
    worst = dict.fromkeys(["M", "bias", "C qd + g", "g", "x", "R", "J"], 0.0)
    first, warnings = inspect(urdf)
    names = first["joint_names"]
    if not names:
        raise ValueError("no movable joint on the chain, nothing to compare")
    # coteleop's chain joints among MuJoCo's (which also has every off-chain
    # joint; coteleop holds those fixed at 0, so they stay 0 here and the
    # chain's block of MuJoCo's quantities is compared).
    jnt = [m.joint(j).id for j in names]
    qadr = [int(m.jnt_qposadr[j]) for j in jnt]
    dadr = [int(m.jnt_dofadr[j]) for j in jnt]
    lo = np.where(m.jnt_limited[jnt], m.jnt_range[jnt, 0], -np.pi)
    hi = np.where(m.jnt_limited[jnt], m.jnt_range[jnt, 1], np.pi)
    n = len(names)
    for _ in range(states):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-1.0, 1.0, n)
        ours, _ = inspect(urdf, q, qd)
        ee = m.body(ours["ee_link"]).id
        d.qpos[:] = m.qpos0
        d.qvel[:] = 0.0
        d.qpos[qadr], d.qvel[dadr] = q, qd
        mujoco.mj_forward(m, d)
        full_m = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full_m)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacBody(m, d, jp, jr, ee)
        diff = {
            "M": full_m[np.ix_(dadr, dadr)] - np.array(ours["mass_matrix"]),
            "bias": d.qfrc_bias[dadr] - np.array(ours["bias"]),
            "C qd + g": d.qfrc_bias[dadr] - (np.array(ours["coriolis_matrix"]) @ qd + np.array(ours["gravity"])),
            "x": d.xpos[ee] - np.array(ours["ee_position"]),
            "R": d.xmat[ee].reshape(3, 3) - np.array(ours["ee_rotation"]),
            "J": np.vstack([jp[:, dadr], jr[:, dadr]]) - np.array(ours["jacobian"]),
        }
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        diff["g"] = d.qfrc_bias[dadr] - np.array(ours["gravity"])
        for k, v in diff.items():
            worst[k] = max(worst[k], float(np.abs(v).max()))
    # Links whose own inertia no rigid body has but whose moving body (the
    # links lumped) is physical: coteleop uses them as given, MuJoCo's
    # balanceinertia changes them, so the two models differ there.
    balanced = sum("lumped with the links fixed to it" in l for l in warnings.splitlines())
    return n, worst, balanced


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("urdf", nargs="+")
    ap.add_argument("--states", type=int, default=20, help="random states per URDF")
    ap.add_argument("--tol", type=float, default=1e-9, help="largest accepted difference")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"MuJoCo {mujoco.__version__}; largest |coteleop - MuJoCo| over {args.states} random states")
    bad = False
    for urdf in args.urdf:
        try:
            n, worst, balanced = check(urdf, args.states, rng)
        except (ValueError, subprocess.CalledProcessError) as e:
            msg = e.stderr.strip() if isinstance(e, subprocess.CalledProcessError) else str(e)
            print(f"{urdf}: not compared: {msg.splitlines()[0] if msg else e}")
            bad = True
            continue
        note = ""
        if balanced:
            note = (f"  [not the same model: {balanced} link inertia(s) that MuJoCo's balanceinertia "
                    "changed, coteleop lumps as given; M and C differ there]")
        else:
            bad |= any(v > args.tol for v in worst.values())
        print(f"{urdf} ({n} DOF): " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()) + note)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
