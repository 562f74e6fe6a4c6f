"""Where the RL cell's physics step spends its time: MJX's collision groups one by one, then the
parts of ``mjx.step``, per environment, for each way cylinders collide
(``clutter_env.CellPhysics.cylinders``). The collision groups are MJX's own (its
``collision_driver`` groups candidate pairs by geom types and mesh, each group one call of a
collision function on at most ``max_geom_pairs`` pairs); they are read from MJX's internals,
pinned in constraints.txt.

    python experiments/rl_cell_profile.py [--envs 128] [--out DIR]
    python experiments/rl_cell_profile.py --drift [--out DIR]

Writes ``rl_cell_profile.json`` and ``.md`` into DIR (default out/rl_cell_profile). Timings:
jitted, vmapped over ``--envs`` environments of dropped scenes after 3 env steps (objects in
contact), warm-up excluded, median of 5, in microseconds per environment.

``--drift`` instead writes ``rl_cell_drift.json`` / ``.md``: for each setting of ``VARIANTS``,
how far the objects of 16 eight-object scenes (the CPU cell's settled drops) move in 1 s with
the gripper open 12 cm above the target, and the contacts active (distance < 0) at the end.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco.mjx._src import collision_driver, constraint, forward, solver

from jaxgrasp.io import versions, write_json_atomic, write_text_atomic
from jaxgrasp.sim import clutter_env


def _us_per_env(f, arg, n_envs: int, repeats: int = 5) -> float:
    jax.block_until_ready(f(arg))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(f(arg))
        times.append(time.perf_counter() - t)
    return float(np.median(times)) / n_envs * 1e6


def profile(physics: clutter_env.CellPhysics, n_envs: int) -> dict:
    scenes = clutter_env.scene_table(list(range(8)))
    env = clutter_env.ClutterGraspEnv(scenes, physics=physics)
    m, mx = env.mj_model, env.sys
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), n_envs))
    step = jax.jit(jax.vmap(env.step))
    for _ in range(3):
        state = step(state, jnp.zeros((n_envs, env.action_size)))
    d = state.pipeline_state

    def per_env(fn):
        return jax.jit(jax.vmap(lambda d_: fn(mx, d_)))

    groups = []
    for key, ids in collision_driver._geom_groups(m).items():
        pairs = np.array(ids)[:, :2]
        kept = pairs[: min(len(pairs), physics.max_geom_pairs)]
        func = collision_driver._COLLISION_FUNC[key.types]
        geoms = jnp.asarray(kept)
        t = _us_per_env(per_env(lambda m_, d_, k=key, g=geoms, f=func: f(m_, d_, k, g)), d, n_envs)
        groups.append({
            "types": "-".join(mujoco.mjtGeom(int(x)).name[7:].lower() for x in key.types),
            "mesh": [int(x) for x in key.data_ids],
            "pairs": len(pairs),
            "computed": len(kept),
            "us_per_env": t,
        })  # fmt: skip
    parts = {
        "env.step (n_frames physics steps)": _us_per_env(
            jax.jit(lambda s: step(s, jnp.zeros((n_envs, env.action_size)))), state, n_envs
        ),
        "mjx.step": _us_per_env(per_env(mjx.step), d, n_envs),
        "collision": _us_per_env(per_env(collision_driver.collision), d, n_envs),
        "make_constraint": _us_per_env(per_env(constraint.make_constraint), d, n_envs),
        "solve": _us_per_env(per_env(solver.solve), d, n_envs),
        "fwd_velocity": _us_per_env(per_env(forward.fwd_velocity), d, n_envs),
    }
    return {"physics": dataclasses.asdict(physics), "groups": groups, "parts_us_per_env": parts}


VARIANTS = (
    {"cylinders": "mesh", "max_geom_pairs": 24},
    {"max_geom_pairs": 24},
    {},
    {"max_geom_pairs": 64},
    {"max_geom_pairs": 24, "iterations": 4, "ls_iterations": 4},
    {"max_geom_pairs": 24, "max_contacts": 64},
    {"max_geom_pairs": 24, "timestep": 0.005, "n_frames": 4},
)


def drift(physics: clutter_env.CellPhysics, n_scenes: int = 16, seconds: float = 1.0) -> dict:
    """Displacement [mm] of the settled objects of eight-object scenes over ``seconds``."""
    scenes = clutter_env.scene_table(list(range(n_scenes)), n_objects=(8, 8))
    env = clutter_env.ClutterGraspEnv(scenes, physics=physics)
    state = jax.jit(jax.vmap(env.reset_to))(jnp.arange(n_scenes))
    q0 = np.asarray(state.pipeline_state.q)
    step = jax.jit(jax.vmap(env.step))
    hold = jnp.tile(jnp.array([0.0, 0.0, 1.0, 0.0, -1.0]), (n_scenes, 1))  # open, above
    for _ in range(round(seconds / float(env.dt))):
        state = step(state, hold)
    q1 = np.asarray(state.pipeline_state.q)
    active = np.asarray(scenes["active"])
    adr = [int(m.jnt_qposadr[m.body_jntadr[m.body(f"obj{i}").id]])
           for m in [env.mj_model] for i in range(clutter_env.N_CLASSES)]  # fmt: skip
    move = np.stack([np.linalg.norm(q1[:, a : a + 3] - q0[:, a : a + 3], axis=1) for a in adr], 1)
    move_mm = 1000 * move[active]
    dist = np.asarray(state.pipeline_state._impl.contact.dist)
    return {
        "physics": dataclasses.asdict(physics),
        "mean_mm": float(move_mm.mean()),
        "max_mm": float(move_mm.max()),
        "active_contacts": (dist < 0).sum(1).tolist(),
    }


def format_drift(result: dict) -> str:
    lines = [f"device: {result['device']}; objects' displacement over 1 s at rest",
             "| setting | mean [mm] | max [mm] | active contacts (min-max) |",
             "|---|---:|---:|---|"]  # fmt: skip
    base = dataclasses.asdict(clutter_env.CellPhysics())
    for r in result["runs"]:
        diff = {k: v for k, v in r["physics"].items() if base[k] != v}
        c = r["active_contacts"]
        lines.append(f"| {diff or 'default'} | {r['mean_mm']:.2f} | {r['max_mm']:.1f} | "
                     f"{min(c)}-{max(c)} |")  # fmt: skip
    return "\n".join(lines)


def format_table(result: dict) -> str:
    lines = [f"device: {result['device']}; {result['n_envs']} environments; us per environment"]
    for r in result["runs"]:
        lines += ["", f"cylinders = {r['physics']['cylinders']}", "",
                  "| collision group | mesh ids | pairs | computed | us |",
                  "|---|---|---:|---:|---:|"]  # fmt: skip
        for g in sorted(r["groups"], key=lambda g: -g["us_per_env"]):
            lines.append(f"| {g['types']} | {g['mesh']} | {g['pairs']} | {g['computed']} | "
                         f"{g['us_per_env']:.0f} |")  # fmt: skip
        total = sum(g["us_per_env"] for g in r["groups"])
        lines += [f"| all groups | | | | {total:.0f} |", "", "| part | us |", "|---|---:|"]
        lines += [f"| {k} | {v:.0f} |" for k, v in r["parts_us_per_env"].items()]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", type=int, default=128, help="parallel environments (default 128)")
    ap.add_argument("--out", default="out/rl_cell_profile", help="output folder")
    ap.add_argument("--drift", action="store_true", help="the drift of VARIANTS instead")
    args = ap.parse_args()
    if args.envs < 1:
        ap.error("--envs must be >= 1")
    dev = jax.devices()[0]
    out = Path(args.out)
    if args.drift:
        runs = [drift(clutter_env.CellPhysics(**v)) for v in VARIANTS]
        result = {"device": f"{dev.platform}: {dev.device_kind}", "runs": runs,
                  "versions": versions()}  # fmt: skip
        write_json_atomic(result, out / "rl_cell_drift.json")
        table = format_drift(result)
        write_text_atomic(out / "rl_cell_drift.md", table + "\n")
        print(table)
        return
    runs = [profile(clutter_env.CellPhysics(cylinders=c), args.envs)
            for c in clutter_env.CYLINDER_COLLISIONS]  # fmt: skip
    result = {"device": f"{dev.platform}: {dev.device_kind}", "n_envs": args.envs, "runs": runs,
              "versions": versions()}  # fmt: skip
    write_json_atomic(result, out / "rl_cell_profile.json")
    table = format_table(result)
    write_text_atomic(out / "rl_cell_profile.md", table + "\n")
    print(table)


if __name__ == "__main__":
    main()
