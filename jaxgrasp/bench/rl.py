"""``jaxgrasp bench rl-env``: environment steps per second of the RL baseline's MJX cell
(``sim.clutter_env.ClutterGraspEnv``) against the number of parallel environments.

Each case resets ``num_envs`` environments on the cell's dropped scenes and times a jitted
``lax.scan`` of ``unroll`` vmapped ``env.step`` calls with uniform random actions (one env step
is ``n_frames`` physics steps): the ceiling PPO's rollouts can reach, since brax's PPO spends
the same steps plus its networks and updates. Warm-up (compile) excluded, median of repeats,
``block_until_ready``. ``physics`` times the cell under other solver settings
(``clutter_env.CellPhysics``; the CLI's ``--physics KEY=VALUE``).
"""

from __future__ import annotations

import dataclasses


def run(
    num_envs: tuple[int, ...] = (2048, 8192, 32768),
    unroll: int = 10,
    repeats: int = 3,
    n_scenes: int = 8,
    progress: bool = True,
    physics=None,
) -> dict:
    """Rows {"num_envs", "env_steps_per_s", "physics_steps_per_s", "seconds", "finite"};
    ``physics``: a ``clutter_env.CellPhysics`` (None: the cell's default)."""
    import jax
    import jax.numpy as jnp
    from tqdm.auto import tqdm

    from jaxgrasp.bench.kinematics import median_seconds_jax
    from jaxgrasp.io import versions
    from jaxgrasp.sim import clutter_env

    if not num_envs or min(num_envs) < 1 or unroll < 1:
        raise ValueError(f"num_envs and unroll must be positive, got {num_envs}, {unroll}")
    physics = clutter_env.CellPhysics() if physics is None else physics
    scenes = clutter_env.scene_table(list(range(n_scenes)))
    env = clutter_env.ClutterGraspEnv(scenes, physics=physics)
    reset = jax.jit(jax.vmap(env.reset))
    n_frames = physics.n_frames

    @jax.jit
    def rollout(state, key):
        def body(s, k):
            a = jax.random.uniform(k, (s.obs.shape[0], env.action_size), minval=-1, maxval=1)
            return jax.vmap(env.step)(s, a), None

        state, _ = jax.lax.scan(body, state, jax.random.split(key, unroll))
        return state

    rows = []
    for n in tqdm(num_envs, desc="rl-env", disable=not progress):
        try:
            state = reset(jax.random.split(jax.random.key(0), n))
            key = jax.random.key(1)
            t = median_seconds_jax(rollout, state, key, repeats=repeats, min_seconds=0.0)
            out = rollout(state, key)
        except Exception as err:  # out of memory at a large count: reported, the rest go on  # noqa: BLE001
            rows.append({"num_envs": int(n), "error": f"{type(err).__name__}: {str(err)[:300]}"})
            continue
        rows.append({
            "num_envs": int(n),
            "seconds": t,
            "env_steps_per_s": n * unroll / t,
            "physics_steps_per_s": n * unroll * n_frames / t,
            "finite": bool(jnp.all(jnp.isfinite(out.obs))),
        })  # fmt: skip
    d = jax.devices()[0]
    return {
        "benchmark": "rl-env",
        "device": f"{d.platform}: {d.device_kind}",
        "unroll": unroll,
        "n_frames": n_frames,
        "physics": dataclasses.asdict(physics),
        "cylinder_spokes": clutter_env.CYLINDER_SPOKES,
        "rows": rows,
        "versions": versions(),
    }


def format_table(r: dict) -> str:
    p = r["physics"]
    lines = [
        f"device: {r['device']}; {r['n_frames']} physics steps of {p['timestep']} s per env "
        f"step, {p['iterations']} solver iterations, {p['max_contacts']} contact slots, "
        f"{p['max_geom_pairs']} pairs per collision group",
        "| environments | env steps/s | physics steps/s | s per unroll of "
        f"{r['unroll']} | finite |",
        "|---:|---:|---:|---:|---|",
    ]
    for row in r["rows"]:
        if "error" in row:
            lines.append(f"| {row['num_envs']} | failed: {row['error'][:80]} | | | |")
            continue
        lines.append(
            f"| {row['num_envs']} | {row['env_steps_per_s']:.3g} | "
            f"{row['physics_steps_per_s']:.3g} | {row['seconds']:.3g} | {row['finite']} |"
        )
    return "\n".join(lines)
