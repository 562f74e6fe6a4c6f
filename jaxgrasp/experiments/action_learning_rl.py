"""Beyond paper A (its Table 1 contrasts action learning with reinforcement learning): a brax
PPO policy trained to grasp and lift the target out of the same cluttered trays, its success
against environment steps next to action learning's.

Simulated setting: ``jaxgrasp.sim.clutter_env`` (the action-learning cell on MJX: paper A's ten
classes, cylinders colliding as octagonal prisms of boxes, the free-floating parallel jaw; no
arm, camera or bin).
Training scenes are dropped from their own seeds (disjoint from the evaluation's); evaluation
runs the deterministic policy once on each of the action-learning reproduction's first
``n_eval_scenes`` scenes (the same seeds, hence the same trays) and counts the target lifted
more than 5 cm at the episode's end. The policy observes the state (the target's pose and class,
its 4 nearest neighbours, the gripper), not images, and one episode is one grasp attempt: a
privileged, single-attempt baseline, where action learning perceives from images, may retry up
to its cycle limit and must also carry the target into the bin.

A killed run resumes from the last checkpoint (brax's ``save_checkpoint_path``, one per
evaluation) with the policy, value function and observation normaliser restored; the
optimiser's moments start again, so a resumed run is close to, not equal to, an uninterrupted
one. A resumed run keeps the uninterrupted run's evaluation grid (the same env steps per epoch,
hence the same compiled epoch and the same points on the curve). The success curve is kept in
``curve.jsonl`` (one line per evaluation); the dropped scenes in ``scenes.npz`` (reused by a
resumed run). ``wall_budget_s`` stops a run, checkpointed, before an epoch that would not end
inside it (for jobs under a time limit): ``run`` then returns ``{"complete": False, ...}`` and
the next call with the same ``out_dir`` goes on.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from jaxgrasp.experiments import common
from jaxgrasp.io import atomic_path, write_text_atomic
from jaxgrasp.stats import wilson_interval

TRAIN_SEED_OFFSET = 1_000_000_000  # training scenes' seeds start here (evaluation's: 0 ..)


@dataclasses.dataclass(frozen=True)
class Config:
    experiment: str
    n_train_scenes: int = 2000
    n_eval_scenes: int = 500  # the action-learning reproduction's episodes 0 .. n - 1
    n_objects: list[int] = dataclasses.field(default_factory=lambda: [4, 8])
    episode_length: int = 100  # actions of 20 ms each
    num_timesteps: int = 10_000_000
    num_envs: int = 2048
    batch_size: int = 1024
    num_minibatches: int = 16
    unroll_length: int = 10
    num_updates_per_batch: int = 4
    learning_rate: float = 3e-4
    entropy_cost: float = 1e-2
    discounting: float = 0.97
    reward_scaling: float = 0.1
    num_evals: int = 11
    # action learning's committed results, plotted next to RL's ("" = none)
    al_results: str = "experiments/results/action_learning_cpu/results.json"
    scene_workers: int = 0  # processes that drop the scenes (0 = one per CPU core, at most 16)
    # wall time [s] of one call, from its start: stop checkpointed before an epoch that would
    # end after it (0 = no limit)
    wall_budget_s: float = 0.0
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0])
    quick: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        if self.experiment != "action-learning-rl":
            raise ValueError(f"experiment must be 'action-learning-rl', got {self.experiment!r}")
        for name in ("n_train_scenes", "n_eval_scenes", "episode_length", "num_envs",
                     "batch_size", "num_minibatches", "unroll_length", "num_updates_per_batch",
                     "num_timesteps"):  # fmt: skip
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.num_evals < 2:
            raise ValueError(f"num_evals must be >= 2 (before and after training), got "
                             f"{self.num_evals}")  # fmt: skip
        if (self.batch_size * self.num_minibatches) % self.num_envs:
            raise ValueError(
                f"batch_size x num_minibatches ({self.batch_size * self.num_minibatches}) must "
                f"be a multiple of num_envs ({self.num_envs}) (brax PPO)"
            )
        lo, hi = self.n_objects
        if not 2 <= lo <= hi <= 10:
            raise ValueError(
                f"n_objects must be [lo, hi] with 2 <= lo <= hi <= 10, got {self.n_objects}"
            )
        if self.learning_rate <= 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        if self.scene_workers < 0:
            raise ValueError(f"scene_workers must be >= 0, got {self.scene_workers}")
        if self.wall_budget_s < 0:
            raise ValueError(f"wall_budget_s must be >= 0 (0 = no limit), got {self.wall_budget_s}")

    @property
    def env_steps_per_training_step(self) -> int:
        return self.batch_size * self.unroll_length * self.num_minibatches

    @property
    def epoch_env_steps(self) -> int:
        """Env steps between evaluations as brax PPO rounds them for the whole run."""
        per = self.env_steps_per_training_step
        return -(-self.num_timesteps // ((self.num_evals - 1) * per)) * per

    @property
    def total_env_steps(self) -> int:
        """Env steps the run trains (brax rounds ``num_timesteps`` up to whole epochs)."""
        return (self.num_evals - 1) * self.epoch_env_steps


def eval_seeds(cfg: Config) -> list[int]:
    """The action-learning reproduction's episode seeds (``action_learning.episode_seed``)."""
    from jaxgrasp.experiments.action_learning import Config as ALConfig
    from jaxgrasp.experiments.action_learning import episode_seed

    al = ALConfig(experiment="action-learning", seeds=list(cfg.seeds))
    return [episode_seed(al, i) for i in range(cfg.n_eval_scenes)]


def train_seeds(cfg: Config) -> list[int]:
    return [TRAIN_SEED_OFFSET + cfg.seeds[0] * 1_000_003 + i for i in range(cfg.n_train_scenes)]


def _cpu_only() -> None:
    import jax

    jax.config.update("jax_platforms", "cpu")


def _scene_chunk(seeds: list[int], n_objects: tuple[int, int]) -> dict:
    from jaxgrasp.sim import clutter_env

    return clutter_env.scene_table(seeds, n_objects)


def scenes(seeds: list[int], n_objects, workers: int = 0) -> dict:
    """``clutter_env.scene_table`` of the seeds, split over processes (MuJoCo on the CPU)."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    n = workers or min(os.cpu_count() or 1, 16)
    chunks = [c.tolist() for c in np.array_split(np.asarray(seeds), n) if len(c)]
    if len(chunks) == 1:
        return _scene_chunk(chunks[0], tuple(n_objects))
    # the workers run MuJoCo only: keep their JAX off the GPU (each would take its memory)
    with ProcessPoolExecutor(
        len(chunks), mp_context=mp.get_context("spawn"), initializer=_cpu_only
    ) as ex:
        parts = list(ex.map(_scene_chunk, chunks, [tuple(n_objects)] * len(chunks)))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def cached_scenes(path: Path, cfg: Config) -> tuple[dict, dict]:
    """The training and evaluation scene tables, from ``path`` (an ``.npz``) when it holds the
    same seeds and object counts, else dropped (``scenes``) and written there atomically."""
    train, evals = train_seeds(cfg), eval_seeds(cfg)
    key = np.asarray(train + evals + list(cfg.n_objects), np.int64)
    if path.exists():
        with np.load(path) as z:
            if "key" in z and np.array_equal(z["key"], key):
                tables = {k: z[k] for k in z.files if k != "key"}
                return _prefixed(tables, "train/"), _prefixed(tables, "eval/")
    train_sc = scenes(train, cfg.n_objects, cfg.scene_workers)
    eval_sc = scenes(evals, cfg.n_objects, cfg.scene_workers)
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, key=key, **{f"train/{k}": v for k, v in train_sc.items()},
                 **{f"eval/{k}": v for k, v in eval_sc.items()})  # fmt: skip
    return train_sc, eval_sc


def _prefixed(tables: dict, prefix: str) -> dict:
    return {k[len(prefix) :]: v for k, v in tables.items() if k.startswith(prefix)}


class _OutOfTime(Exception):
    """Raised from brax's per-evaluation callback once the wall budget leaves no epoch."""


def make_evaluator(env, episode_length: int):
    """A jitted ``success(make_policy, params) -> (n_scenes,) bool``: the deterministic policy
    once from each of ``env``'s scenes; success = the target lifted at the last step."""
    import jax
    import jax.numpy as jnp

    idx = jnp.arange(env.n_scenes)

    def rollout(policy, params):
        pi = policy(params, deterministic=True)
        state = jax.vmap(env.reset_to)(idx)

        def body(s, key):
            a, _ = pi(s.obs, key)
            return jax.vmap(env.step)(s, a), None

        keys = jax.random.split(jax.random.PRNGKey(0), episode_length)
        state, _ = jax.lax.scan(body, state, keys)
        ok = jnp.all(jnp.isfinite(state.obs), axis=-1)
        return (state.metrics["lifted"] > 0.5) & ok

    return jax.jit(rollout, static_argnums=0)


def _latest_checkpoint(ckpt_dir: Path) -> tuple[Path | None, int]:
    """The newest checkpoint and the run's env steps at it. Layout: ckpt_dir/<steps before the
    call>/<steps within the call> (brax numbers a call's checkpoints from its own start)."""
    best, best_steps = None, 0
    for p in ckpt_dir.glob("[0-9]" * 12 + "/" + "[0-9]" * 12) if ckpt_dir.exists() else []:
        steps = int(p.parent.name) + int(p.name)
        if steps > best_steps:
            best, best_steps = p, steps
    return best, best_steps


def al_reference(path: str) -> dict:
    """Action learning's success rates from its results.json ({} if absent)."""
    p = Path(path)
    if not path or not p.exists():
        return {}
    rows = json.loads(p.read_text())["rows"]
    out = {}
    for r in rows:
        m = r["metric"]
        if m.startswith("success rate with") or m.startswith("success rate without"):
            out[m] = r["ours"]
        if m == "grasps per episode with action learning":
            out[m] = r["ours"]
    return out


def run(cfg: Config, out_dir: str | Path, *, progress: bool = True) -> dict:
    import functools

    from brax.training.acme import specs
    from brax.training.agents.ppo import checkpoint as ppo_checkpoint
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo
    from tqdm.auto import tqdm

    from jaxgrasp.sim import clutter_env

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    t0 = time.perf_counter()
    train_sc, eval_sc = cached_scenes(out / "scenes.npz", cfg)
    scene_s = time.perf_counter() - t0
    env = clutter_env.ClutterGraspEnv(train_sc)
    eval_env = clutter_env.ClutterGraspEnv(eval_sc)
    success = make_evaluator(eval_env, cfg.episode_length)

    ckpt_dir = (out / "checkpoints").resolve()
    restore, done_steps = _latest_checkpoint(ckpt_dir)
    curve_path = out / "curve.jsonl"
    curve = []
    if restore is not None and curve_path.exists():
        curve = [json.loads(s) for s in curve_path.read_text().splitlines() if s.strip()]
        curve = [c for c in curve if c["env_steps"] <= done_steps]
    write_text_atomic(curve_path, "".join(json.dumps(c) + "\n" for c in curve))
    remaining = cfg.total_env_steps - done_steps
    # the epochs left, each as long as the uninterrupted run's (brax sizes a call's epochs from
    # its num_timesteps / (num_evals - 1)): the same grid, the same compiled epoch
    epochs_left = -(-remaining // cfg.epoch_env_steps)
    bar = tqdm(total=cfg.total_env_steps, initial=done_steps, unit="step", disable=not progress,
               desc="PPO env steps")  # fmt: skip

    save_dir = ckpt_dir / f"{done_steps:012d}"
    last_t = [None]  # when the last callback ended [s from t_start]: cycles are timed between

    def out_of_time(now: float) -> bool:
        """Would the next epoch, evaluation and checkpoint end after the wall budget? Judged by
        the last cycle (epoch + evaluation + checkpoint; the first one's includes compiling)."""
        if not cfg.wall_budget_s or last_t[0] is None:
            return False
        return now + 1.1 * (now - last_t[0]) + 20.0 > cfg.wall_budget_s  # 20 s: save, exit

    def policy_params_fn(step, make_policy, params):
        total = done_steps + int(step)
        if restore is not None and step == 0:
            last_t[0] = time.perf_counter() - t_start
            return  # the restored policy's point is on the curve already
        s = np.asarray(success(make_policy, params))
        k = int(s.sum())
        point = {"env_steps": total, "k": k, "n": int(s.size), "rate": k / s.size,
                 "ci95": list(wilson_interval(k, int(s.size))),
                 "wall_s": time.perf_counter() - t_start}  # fmt: skip
        curve.append(point)
        with open(curve_path, "a") as f:
            f.write(json.dumps(point) + "\n")
        bar.update(total - bar.n)
        bar.set_postfix(success=f"{point['rate']:.3f}")
        if not progress:  # a line per evaluation, for logs
            print(f"env steps {total}: success {point['rate']:.3f} ({k}/{s.size}), "
                  f"{point['wall_s']:.0f} s", flush=True)  # fmt: skip
        now = time.perf_counter() - t_start
        if 0 < total < cfg.total_env_steps and out_of_time(now):
            # brax saves its checkpoint after this callback returns: save it here, then stop
            ppo_checkpoint.save(save_dir, int(step), params, ckpt_config)
            raise _OutOfTime(total)
        last_t[0] = now

    t0 = time.perf_counter()
    stopped_at = None
    if remaining > 0:
        ckpt_config = ppo_checkpoint.network_config(
            observation_size=specs.Array((env.observation_size,), np.dtype("float32")),
            action_size=env.action_size,
            normalize_observations=True,
            network_factory=ppo_networks.make_ppo_networks,
        )
        train = functools.partial(
            ppo.train,
            environment=env,
            num_timesteps=remaining,
            episode_length=cfg.episode_length,
            num_envs=cfg.num_envs,
            batch_size=cfg.batch_size,
            num_minibatches=cfg.num_minibatches,
            unroll_length=cfg.unroll_length,
            num_updates_per_batch=cfg.num_updates_per_batch,
            learning_rate=cfg.learning_rate,
            entropy_cost=cfg.entropy_cost,
            discounting=cfg.discounting,
            reward_scaling=cfg.reward_scaling,
            normalize_observations=True,
            num_evals=epochs_left + 1,
            run_evals=False,  # our evaluator runs the action-learning scenes instead
            seed=cfg.seeds[0],
            policy_params_fn=policy_params_fn,
            save_checkpoint_path=str(save_dir),
        )
        if restore is not None:
            train = functools.partial(
                train, restore_checkpoint_path=str(restore), restore_value_fn=True
            )
        try:
            train()
        except _OutOfTime as stop:
            stopped_at = int(stop.args[0])
    train_s = time.perf_counter() - t0
    bar.close()
    if stopped_at is not None:
        wall_s = time.perf_counter() - t_start
        return {
            "complete": False,
            "env_steps": stopped_at,
            "total_env_steps": cfg.total_env_steps,
            "curve": curve,
            "wall_s": wall_s,
        }

    final = curve[-1]
    al = al_reference(cfg.al_results)
    rows = [
        common.row(
            "RL (PPO) success, target lifted, after training", "fraction", None, final["rate"]
        ),  # fmt: skip
        common.row("  95% CI low (RL)", "fraction", None, final["ci95"][0]),
        common.row("  95% CI high (RL)", "fraction", None, final["ci95"][1]),
        common.row("RL environment steps (20 ms actions)", "steps", None, final["env_steps"]),
        common.row("RL success before training", "fraction", None, curve[0]["rate"]),
        common.row("RL training wall time", "s", None, train_s),
    ]
    for m, v in al.items():
        rows.append(common.row(f"action learning reference: {m}", "", None, v))
    figures = [plot_curve(out, curve, al)]
    scene = common.scene_media(media, cfg, out)
    setting = (
        "simulated, MJX (jaxgrasp.sim.clutter_env): paper A's cluttered tray, the same scenes as "
        "the action-learning reproduction for evaluation; brax PPO on the state (privileged), "
        "one attempt per episode, success = target lifted > 5 cm at the episode's end"
    )
    result = common.results_document(
        "action-learning-rl",
        cfg,
        rows,
        setting=setting,
        extra={
            "curve": curve,
            "figures": figures,
            "media": scene,
            "scene_seconds": scene_s,
            "wall_s": time.perf_counter() - t_start,
        },
    )
    common.write_results(out, result, title="RL baseline (brax PPO) vs action learning")
    return result


def media(cfg: Config, out: str | Path) -> list[str]:
    """``scene.png``: the first evaluation scene in the MJX-ready cell (its cylinders drawn, no
    arm), the gripper at its start 12 cm above the target, from above the tray."""
    # isort: off
    from jaxgrasp.sim import clutter_env, media as media_lib  # first: jaxgrasp.sim picks MUJOCO_GL
    import mujoco

    # isort: on

    model = clutter_env.mjx_cell_model()
    table = clutter_env.scene_table(eval_seeds(cfg)[:1])
    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[model.body_jntadr[model.body(f"obj{i}").id]]
           for i in range(clutter_env.N_CLASSES)]  # fmt: skip
    for i, a in enumerate(adr):
        data.qpos[a : a + 7] = table["obj_qpos"][0, i]
    t = table["obj_qpos"][0, table["target"][0], :3]
    g = model.jnt_qposadr[model.joint("gx").id]
    data.qpos[g : g + 6] = [t[0], t[1], t[2] + 0.12, 0.0, 0.0, 0.0]
    mujoco.mj_forward(model, data)
    cam = media_lib.OverviewCamera(model, (float(t[0]), float(t[1]), 0.0), distance=0.6,
                                   elevation=-60.0)  # fmt: skip
    try:
        return [media_lib.save_png(Path(out) / "scene.png", cam.render(data))]
    finally:
        cam.close()


def plot_curve(out: Path, curve: list[dict], al: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([c["env_steps"] for c in curve], float)
    rate = np.array([c["rate"] for c in curve])
    lo = np.array([c["ci95"][0] for c in curve])
    hi = np.array([c["ci95"][1] for c in curve])
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(steps, rate, "o-", label="RL (brax PPO), one attempt, lifted")
    ax.fill_between(steps, lo, hi, alpha=0.2)
    styles = iter(["--", ":", "-.", (0, (5, 1))])
    for m, v in al.items():
        if m.startswith("success rate"):
            ax.axhline(v, ls=next(styles, "--"), color="k", lw=1,
                       label=m.replace("success rate ", "").replace(", cycle", ","))  # fmt: skip
    ax.set_xlabel("environment steps (20 ms actions)")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return common.save_png(fig, out, "rl_success_vs_steps.png")
