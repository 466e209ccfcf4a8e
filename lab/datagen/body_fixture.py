"""MuJoCo's own forward kinematics of the three planar bodies, as a test fixture.

The core draws Hopper, Walker2d and HalfCheetah from their positions (`shared/src/body.rs`:
the link lengths and joint layout of the Gymnasium v5 MuJoCo XML assets, written once). This
script asks MuJoCo itself where every body, joint and capsule is for a handful of states per
system and writes them to `tests/fixtures/body-mujoco.json`; the core's test
(`cargo test -p rlsysid-core body`) reproduces every number to 1e-5.

The states per system: the model's initial pose (qpos0, what `reset()` perturbs by at most
5e-3 / 0.1), rows of the longest episode of the D4RL-like test file (`data/<env>-mixed-test-v2.hdf5`,
the file the playground's episodes come from: its first row, a third and two thirds in, its
last row), the file's row with the largest |rooty| (a body tipped over, falling), and one
synthetic pose with every hinge at +0.6 rad and one at -0.6 rad past the data's range, so that
each joint's axis sign shows in the numbers.

What is recorded per state, in the x-z plane (the bodies move in it; y stays 0):
- every body's frame: `xpos` (x, z) and its angle about y from `xmat`
  (R_y(phi) = [[c, 0, s], [0, 1, 0], [-s, 0, c]], phi = atan2(xmat[0,2], xmat[0,0]));
- every joint's anchor `xanchor` (x, z);
- every capsule of the body (the floor left out): its two end points
  `geom_xpos -/+ half_length * z-axis of geom_xmat` (a, then b), and its radius.

Run from anywhere (the script finds the repository root):

    .venv-torch/bin/python lab/datagen/body_fixture.py            # writes tests/fixtures/body-mujoco.json
    .venv-torch/bin/python lab/datagen/body_fixture.py --check    # exits 1 if the committed file differs

`.venv-datagen` works as well (it needs mujoco, gymnasium and h5py only).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import gymnasium
import h5py
import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
ASSETS = Path(gymnasium.__file__).resolve().parent / "envs" / "mujoco" / "assets"
OUT = ROOT / "tests" / "fixtures" / "body-mujoco.json"

# (name as the core spells it, XML asset, the D4RL-like test file)
SYSTEMS = [
    ("Hopper", "hopper.xml", "data/hopper-mixed-test-v2.hdf5"),
    ("Walker2d", "walker2d.xml", "data/walker2d-mixed-test-v2.hdf5"),
    ("HalfCheetah", "half_cheetah.xml", "data/halfcheetah-mixed-test-v2.hdf5"),
]


def episodes(f: h5py.File) -> list[tuple[int, int]]:
    """(start, length) of each episode, split where the D4RL file says one ends."""
    ends = np.logical_or(f["terminals"][()], f["timeouts"][()])
    out, start = [], 0
    for i, e in enumerate(ends):
        if e:
            out.append((start, i + 1 - start))
            start = i + 1
    if start < len(ends):
        out.append((start, len(ends) - start))
    return out


def states(model: mujoco.MjModel, data_file: Path) -> list[tuple[str, np.ndarray]]:
    """The states of one system: the initial pose, rows of the data, two synthetic poses."""
    out = [("initial pose (qpos0)", model.qpos0.copy())]
    with h5py.File(data_file, "r") as f:
        qpos = f["infos/qpos"][()]
        eps = episodes(f)
    k = max(range(len(eps)), key=lambda i: (eps[i][1], -i))
    start, n = eps[k]
    for row in sorted({0, n // 3, 2 * n // 3, n - 1}):
        out.append((f"{data_file.name}#{k} row {row}", qpos[start + row].copy()))
    fall = int(np.argmax(np.abs(qpos[:, 2])))
    out.append((f"{data_file.name} row {fall} of the file (largest |rooty|)", qpos[fall].copy()))
    for sign in (1.0, -1.0):
        q = model.qpos0.copy()
        q[0], q[1], q[2] = 0.3, q[1] + 0.1, sign * 0.2
        q[3:] = sign * 0.6
        out.append((f"synthetic: rooty {sign * 0.2:+.1f}, every hinge {sign * 0.6:+.1f} rad", q))
    return out


def xz(v) -> list[float]:
    return [float(v[0]), float(v[2])]


def record(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> dict:
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    name = lambda kind, i: mujoco.mj_id2name(model, kind, i)
    bodies = []
    for b in range(1, model.nbody):
        m = data.xmat[b]
        assert abs(m[4] - 1.0) < 1e-12, "a planar body turns about y only"
        bodies.append(
            {"name": name(mujoco.mjtObj.mjOBJ_BODY, b), "pos": xz(data.xpos[b]), "angle": math.atan2(m[2], m[0])}
        )
    joints = [
        {"name": name(mujoco.mjtObj.mjOBJ_JOINT, j), "anchor": xz(data.xanchor[j])} for j in range(model.njnt)
    ]
    geoms = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == 0:
            continue  # the floor
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
        c, zaxis = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)[:, 2]
        half, radius = model.geom_size[g][1], model.geom_size[g][0]
        geoms.append(
            {
                "name": name(mujoco.mjtObj.mjOBJ_GEOM, g),
                "body": name(mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[g])),
                "a": xz(c - half * zaxis),
                "b": xz(c + half * zaxis),
                "radius": float(radius),
            }
        )
    return {"qpos": [float(x) for x in qpos], "bodies": bodies, "joints": joints, "geoms": geoms}


def build() -> dict:
    systems = []
    for env, xml, data_file in SYSTEMS:
        path = ASSETS / xml
        model = mujoco.MjModel.from_xml_path(str(path))
        data = mujoco.MjData(model)
        rows = []
        for what, q in states(model, ROOT / data_file):
            r = record(model, data, q)
            rows.append({"state": what, **r})
        systems.append(
            {
                "env": env,
                "asset": f"gymnasium/envs/mujoco/assets/{xml}",
                "asset_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                "nq": int(model.nq),
                "states": rows,
            }
        )
    return {
        "what": "MuJoCo's forward kinematics (mj_kinematics) of the Gymnasium v5 bodies in the x-z plane: "
        "body frames (xpos, angle about y), joint anchors (xanchor), capsule end points "
        "(geom_xpos -/+ half length along the geom's z axis) and radii",
        "made_by": "lab/datagen/body_fixture.py",
        "mujoco_version": mujoco.__version__,
        "gymnasium_version": gymnasium.__version__,
        "systems": systems,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed file instead of writing it")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    text = json.dumps(build(), indent=1) + "\n"
    if args.check:
        same = args.out.is_file() and args.out.read_text() == text
        print(f"{args.out}: {'up to date' if same else 'DIFFERS'}")
        return 0 if same else 1
    args.out.write_text(text)
    n = sum(len(s["states"]) for s in json.loads(text)["systems"])
    print(f"wrote {args.out} ({n} states, {len(text)} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
