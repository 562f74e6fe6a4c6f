"""The ``jaxgrasp`` command: ``info``, ``reproduce``, ``sweep`` and ``bench``.

Thin by design: argument parsing here, the work in library modules that tests import.
"""

from __future__ import annotations

import argparse
import sys


def _info(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    import jaxgrasp as jg
    from jaxgrasp.io import versions

    print("jaxgrasp", jg.__version__)
    for k, v in versions().items():
        print(f"  {k:20s} {v}")
    print(
        "JAX devices:",
        ", ".join(f"{d.platform}:{getattr(d, 'device_kind', '')}" for d in jax.devices()),
    )
    print("robots:")
    for name in jg.robots.names():
        c = jg.robots.load(name)
        lo, hi = np.rad2deg(np.asarray(c.lower)), np.rad2deg(np.asarray(c.upper))
        reach = float(np.sum(np.abs(np.asarray(c.a))) + np.sum(np.abs(np.asarray(c.d))))
        print(
            f"  {name:12s} {c.n_joints} joints, {c.convention} DH, |a|+|d| {reach:.3f} m, "
            + "limits [deg] "
            + " ".join(f"[{a:.0f},{b:.0f}]" for a, b in zip(lo, hi, strict=True))
        )
    return 0


def _parse_batches(text: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(float(x)) for x in text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated batch sizes like 1e3,1e4, got {text!r}"
        ) from err
    if not vals or min(vals) < 1:
        raise argparse.ArgumentTypeError(f"batch sizes must be positive, got {text!r}")
    return vals


def _bench_kinematics(args: argparse.Namespace) -> int:
    import jaxgrasp as jg
    from jaxgrasp.bench import kinematics as bk
    from jaxgrasp.io import write_json_atomic

    try:
        jg.robots.resolve(args.robot, tip=args.tip, base=args.base)
    except ValueError as err:
        print(f"error: --robot: {err}", file=sys.stderr)
        return 2
    kwargs = {}
    if args.quick:
        kwargs.update(
            fk_batches=(10**3, 10**4, 10**5),
            ik_batches=(10**3,),
            anchor_max_batch=10**4,
            pk_ik_max_batch=10**3,
            repeats=3,
        )
    if args.fk_batches:
        kwargs["fk_batches"] = args.fk_batches
    if args.ik_batches:
        kwargs["ik_batches"] = args.ik_batches
    if args.repeats:
        kwargs["repeats"] = args.repeats
    for name in ("anchor_max_batch", "mjx_max_batch"):
        if getattr(args, name) is not None:
            kwargs[name] = getattr(args, name)
    if args.min_seconds is not None:
        if args.min_seconds < 0:
            print(f"error: --min-seconds must be >= 0, got {args.min_seconds}", file=sys.stderr)
            return 2
        kwargs["min_seconds"] = args.min_seconds
    result = bk.run(
        args.robot,
        anchors=not args.no_anchors,
        progress=not args.no_progress,
        tip=args.tip,
        base=args.base,
        **kwargs,
    )
    print(bk.format_table(result))
    if args.ik_success:
        result["ik_success"] = bk.ik_success(args.ik_success, progress=not args.no_progress)
        print("\n" + bk.format_ik_success(result["ik_success"]))
    write_json_atomic(result, args.out)
    print(f"\nwrote {args.out}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    import importlib

    from jaxgrasp import config as config_lib
    from jaxgrasp.experiments import CONFIG_DIR, REPRODUCTIONS, version_drift

    if args.list or args.name is None:
        for name, (_, cfg_file, what) in REPRODUCTIONS.items():
            print(f"{name:26s} {what} (default config configs/{cfg_file})")
        return 0
    if args.name not in REPRODUCTIONS:
        print(
            f"error: reproduction must be one of {list(REPRODUCTIONS)}, got {args.name!r}",
            file=sys.stderr,
        )
        return 2
    module_name, cfg_file, _ = REPRODUCTIONS[args.name]
    module = importlib.import_module(module_name)
    path = args.config or str(CONFIG_DIR / cfg_file)
    try:
        cfg = config_lib.load(path, module.Config, args.set or [])
        if args.quick:
            cfg = config_lib.load(path, module.Config, list(cfg.quick) + list(args.set or []))
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = args.out or f"out/{args.name}{'-quick' if args.quick else ''}"
    if args.media_only:  # pictures of the scene for a run already in ``out``
        from pathlib import Path

        from jaxgrasp.experiments import common

        Path(out).mkdir(parents=True, exist_ok=True)
        names = module.media(cfg, out)
        common.add_media(Path(out), names)
        print(f"wrote {', '.join(names)} in {out}")
        return 0
    for message in version_drift():
        # said up front: a run under another MuJoCo looks like a reproduction but has other scenes
        print(f"warning: {message}", file=sys.stderr)
    result = module.run(cfg, out, progress=not args.no_progress)
    if result.get("complete") is False:  # stopped at its wall budget, checkpointed
        print(
            f"\nstopped at the wall budget after {result['env_steps']} of "
            f"{result['total_env_steps']} env steps; the same command resumes from {out}"
        )
        return 75  # EX_TEMPFAIL: not finished, try again
    print(f"\n{len(result['rows'])} rows; wrote {out}/results.json, {out}/report.md")
    for r in result["rows"]:
        paper = "" if r["paper"] is None else f" (paper {r['paper']:g})"
        print(f"  {r['metric']}: {r['ours']:.4g} {r['unit']}{paper}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from jaxgrasp import sweep
    from jaxgrasp.experiments import REPRODUCTIONS

    try:
        if args.config.endswith((".yaml", ".yml")) or Path(args.config).is_file():
            kw = sweep.load_spec_file(args.config)
        elif args.config in REPRODUCTIONS:
            kw = {"reproduction": args.config}
        else:
            raise ValueError(
                f"CONFIG must be a sweep YAML file or one of {list(REPRODUCTIONS)}, "
                f"got {args.config!r}"
            )
        axes = {a.key: a for a in kw.get("axes", ())}
        axes.update({a.key: a for a in map(sweep.parse_axis, args.grid or [])})
        kw["axes"] = tuple(axes.values())
        kw["fixed"] = tuple(kw.get("fixed", ())) + tuple(args.set or [])
        for name in ("metric", "mode", "search", "trials", "seed"):
            if getattr(args, name) is not None:
                kw[name] = getattr(args, name)
        if args.quick:
            kw["quick"] = True
        spec = sweep.SweepSpec(**kw)
        out = args.out or f"out/sweep-{spec.reproduction}"
        result = sweep.run(
            spec,
            out,
            backend=args.backend,
            progress=not args.no_progress,
            ray_address=args.ray_address,
            max_concurrent=args.max_concurrent,
        )
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    keys = [a.key for a in spec.axes]
    print(f"\n{len(result['trials'])} trials; metric: {result['metric']} ({spec.mode})")
    for r in result["trials"]:
        setting = ", ".join(f"{k}={r['overrides'][k]}" for k in keys)
        value = "n/a" if r["value"] is None else f"{r['value']:.4g} {r['unit']}"
        print(f"  {setting}: {value}")
    if result["best"] is not None:
        best = ", ".join(f"{k}={result['best']['overrides'][k]}" for k in keys)
        print(f"best: {best} ({result['best']['value']:.4g})")
    for e in result["errors"]:
        print(f"error in trial {e['overrides']}: {e['error']}", file=sys.stderr)
    print(f"wrote {out}/sweep.csv, {out}/sweep.json, {out}/sweep.png")
    return 1 if result["errors"] else 0


def _bench_grasp(args: argparse.Namespace) -> int:
    from jaxgrasp.bench import grasp as bg
    from jaxgrasp.io import write_json_atomic

    kwargs = {}
    if args.quick:
        kwargs.update(n_contours=32, n_points=128, numpy_contours=4, trial_batch=8, repeats=3)
    if args.trial_batch is not None:
        if args.trial_batch < 1:
            raise SystemExit(f"--trial-batch must be >= 1, got {args.trial_batch}")
        kwargs["trial_batch"] = args.trial_batch
    result = bg.run(**kwargs)
    print(bg.format_table(result))
    write_json_atomic(result, args.out)
    print(f"\nwrote {args.out}")
    return 0


def _bench_train_many(args: argparse.Namespace) -> int:
    from jaxgrasp.bench import train_many
    from jaxgrasp.io import write_json_atomic

    result = train_many.run(ks=args.ks, repeats=args.repeats, progress=not args.no_progress)
    print(train_many.format_table(result))
    write_json_atomic(result, args.out)
    print(f"\nwrote {args.out}")
    return 0


def _bench_scaling(args: argparse.Namespace) -> int:
    from jaxgrasp.bench import scaling
    from jaxgrasp.io import write_json_atomic

    try:
        result = scaling.run(
            devices=args.devices,
            repeats=args.repeats,
            workloads=tuple(w.strip() for w in args.workloads.split(",")),
            progress=not args.no_progress,
        )
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(scaling.format_table(result))
    write_json_atomic(result, args.out)
    print(f"\nwrote {args.out}")
    return 0 if not result["failed"] else 1


def _bench_rl_env(args: argparse.Namespace) -> int:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from jaxgrasp.bench import rl
    from jaxgrasp.config import with_overrides
    from jaxgrasp.io import write_json_atomic
    from jaxgrasp.sim.clutter_env import CellPhysics

    try:
        physics = with_overrides(CellPhysics(), args.physics)
    except (ValueError, TypeError) as err:
        print(f"error: --physics: {err}", file=sys.stderr)
        return 2
    result = rl.run(args.num_envs, args.unroll, args.repeats, progress=not args.no_progress,
                    physics=physics)  # fmt: skip
    print(rl.format_table(result))
    write_json_atomic(result, args.out)
    print(f"\nwrote {args.out}")
    return 0


def _bench_diagnostic(args: argparse.Namespace) -> int:
    from jaxgrasp.bench import diagnostics
    from jaxgrasp.io import write_json_atomic

    try:
        if args.benchmark == "fk-breakdown":
            rows = diagnostics.fk_breakdown(args.batch, args.robot)
        elif args.benchmark == "fk-pallas":
            block = None if args.block == "auto" else int(args.block)
            rows = diagnostics.fk_pallas(block, args.warps, args.qload, args.batch, args.robot)
        else:
            rows = diagnostics.grasp_breakdown(args.contours, args.points)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.out:
        write_json_atomic({"benchmark": args.benchmark, "rows": rows}, args.out)
        print(f"\nwrote {args.out}")
    return 0


def _positive_int(text: str) -> int:
    try:
        v = int(float(text))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from err
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxgrasp", description="Differentiable robot kinematics and grasping research in JAX."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p_info = sub.add_parser("info", help="versions, JAX devices and the registered robots")
    p_info.set_defaults(func=_info)
    p_rep = sub.add_parser("reproduce", help="reproduce a paper's experiment from a YAML config")
    p_rep.add_argument("name", nargs="?", help="which reproduction (see --list)")
    p_rep.add_argument("--list", action="store_true", help="list the reproductions")
    p_rep.add_argument(
        "--config", help="YAML config (default: the reproduction's file in configs/)"
    )
    p_rep.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set train.epochs=200 (repeatable)",
    )
    p_rep.add_argument(
        "--quick",
        action="store_true",
        help="the config's quick setting: a small real run for the CPU",
    )
    p_rep.add_argument("--out", help="output folder (default out/NAME[-quick])")
    p_rep.add_argument(
        "--media-only",
        action="store_true",
        help="only render the scene's pictures (PNG, GIF) into --out and name them in its report",
    )
    p_rep.add_argument("--no-progress", action="store_true", help="no progress bars")
    p_rep.set_defaults(func=_reproduce)
    p_sw = sub.add_parser(
        "sweep",
        help="sweep a reproduction's config keys (grid or optuna; here or on Ray Tune)",
        description="Each trial is `jaxgrasp reproduce NAME` with --set overrides, in "
        "OUT/trials/<id>/; OUT/sweep.csv, sweep.json and sweep.png hold the results. The same "
        "command again resumes: finished trials are not rerun.",
    )
    p_sw.add_argument(
        "config", metavar="CONFIG", help="a reproduction's name, or a sweep YAML (configs/sweep_*)"
    )
    p_sw.add_argument(
        "--grid",
        action="append",
        metavar="KEY=V1,V2,...",
        help="a swept key and its values (repeatable; KEY=LOW:HIGH or KEY=log:LOW:HIGH: a float "
        "range, with --search optuna)",
    )
    p_sw.add_argument(
        "--metric", help="the results row to compare (its name or a unique part; default the first)"
    )
    p_sw.add_argument("--mode", choices=("max", "min"), help="which way is better (default max)")
    p_sw.add_argument("--search", choices=("grid", "optuna"), help="default grid")
    p_sw.add_argument("--trials", type=_positive_int, help="trials of an optuna search")
    p_sw.add_argument("--seed", type=int, help="optuna's sampler seed (default 0)")
    p_sw.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="a fixed override of every trial"
    )
    p_sw.add_argument("--quick", action="store_true", help="trials from the quick setting")
    p_sw.add_argument("--backend", choices=("local", "ray"), default="local", help="default local")
    p_sw.add_argument("--ray-address", help="an existing Ray cluster (default: start one here)")
    p_sw.add_argument(
        "--max-concurrent", type=_positive_int, help="trials at once on Ray (default: resources)"
    )
    p_sw.add_argument("--out", help="the sweep's folder (default out/sweep-NAME)")
    p_sw.add_argument("--no-progress", action="store_true", help="no progress bars")
    p_sw.set_defaults(func=_sweep)
    p_bench = sub.add_parser("bench", help="benchmarks against anchor libraries (table + JSON)")
    bench_sub = p_bench.add_subparsers(dest="benchmark", required=True)
    p_kin = bench_sub.add_parser(
        "kinematics",
        help="fk / jacobian / ik throughput vs pytorch_kinematics, MJX and a plain DH product",
    )
    p_kin.add_argument(
        "--robot",
        default="edo",
        help="robot name (see `jaxgrasp info`) or a URDF / MJCF file; default edo",
    )
    p_kin.add_argument("--tip", help="with a robot file: the tip link (URDF) or body / site (MJCF)")
    p_kin.add_argument("--base", help="with a robot file: the base link or body (default the root)")
    p_kin.add_argument(
        "--quick", action="store_true", help="small batches (CPU smoke run, ~1 minute)"
    )
    p_kin.add_argument(
        "--fk-batches", type=_parse_batches, help="fk/jacobian batch sizes, e.g. 1e3,1e5,1e7"
    )
    p_kin.add_argument("--ik-batches", type=_parse_batches, help="ik batch sizes, e.g. 1e3,1e5")
    p_kin.add_argument("--repeats", type=int, help="timed repeats per case (median is reported)")
    p_kin.add_argument(
        "--anchor-max-batch",
        type=lambda t: _parse_batches(t)[0],
        help="largest fk/jacobian batch the anchors are measured at (default 1e6), e.g. 1e5",
    )
    p_kin.add_argument(
        "--mjx-max-batch",
        type=lambda t: _parse_batches(t)[0],
        help="the same for MJX alone (its kinematics of a robot file are slow on a CPU)",
    )
    p_kin.add_argument(
        "--min-seconds",
        type=float,
        help="time calls per case until they add up to this (default 0.3 on a GPU, 0 on a CPU)",
    )
    p_kin.add_argument(
        "--ik-success",
        type=int,
        metavar="N",
        default=0,
        help="also measure IK success on N random targets for every robot",
    )
    p_kin.add_argument("--no-anchors", action="store_true", help="measure jaxgrasp only")
    p_kin.add_argument("--no-progress", action="store_true", help="no progress bar")
    p_kin.add_argument("--out", default="out/bench_kinematics.json", help="JSON output path")
    p_kin.set_defaults(func=_bench_kinematics)
    p_gr = bench_sub.add_parser(
        "grasp", help="antipodal pair evaluations/s (vs NumPy) and MJX grasp trials/s"
    )
    p_gr.add_argument("--quick", action="store_true", help="small sizes (CPU smoke run, ~1 minute)")
    p_gr.add_argument(
        "--trial-batch",
        type=int,
        default=None,
        help="MJX environments per rollout (default 4096; --quick 8)",
    )
    p_gr.add_argument("--out", default="out/bench_grasp.json", help="JSON output path")
    p_gr.set_defaults(func=_bench_grasp)
    p_tm = bench_sub.add_parser(
        "train-many",
        help="K IK-MLP trainings at once (vmap) against K one after another, one device",
    )
    p_tm.add_argument(
        "--ks", type=_parse_batches, default=(1, 2, 4, 8, 16), help="K values (default 1,2,4,8,16)"
    )
    p_tm.add_argument("--repeats", type=_positive_int, default=5, help="timed epochs per case")
    p_tm.add_argument("--no-progress", action="store_true", help="no progress bar")
    p_tm.add_argument("--out", default="out/bench_train_many.json", help="JSON output path")
    p_tm.set_defaults(func=_bench_train_many)
    p_sc = bench_sub.add_parser(
        "scaling",
        help="FK, IK, grasp trials and IK-MLP training against the number of devices",
    )
    p_sc.add_argument(
        "--devices", type=_parse_batches, default=(1, 2, 4), help="device counts (default 1,2,4)"
    )
    p_sc.add_argument(
        "--workloads",
        default="fk,ik,grasp_trials,ik_mlp_train",
        help="comma-separated, of fk,ik,grasp_trials,ik_mlp_train (default all)",
    )
    p_sc.add_argument("--repeats", type=_positive_int, default=3, help="timed runs per case")
    p_sc.add_argument("--no-progress", action="store_true", help="no progress bar")
    p_sc.add_argument("--out", default="out/bench_scaling.json", help="JSON output path")
    p_sc.set_defaults(func=_bench_scaling)
    p_rl = bench_sub.add_parser(
        "rl-env", help="env steps/s of the RL baseline's MJX cell against parallel environments"
    )
    p_rl.add_argument(
        "--num-envs",
        type=_parse_batches,
        default=(2048, 8192, 32768),
        help="environment counts (default 2048,8192,32768)",
    )
    p_rl.add_argument("--unroll", type=_positive_int, default=10, help="env steps per timing")
    p_rl.add_argument("--repeats", type=_positive_int, default=3, help="timed unrolls per case")
    p_rl.add_argument(
        "--physics",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a solver setting of the cell (sim.clutter_env.CellPhysics: timestep, n_frames, "
        "iterations, ls_iterations, max_geom_pairs, max_contacts); repeatable",
    )
    p_rl.add_argument("--no-progress", action="store_true", help="no progress bar")
    p_rl.add_argument("--out", default="out/bench_rl_env.json", help="JSON output path")
    p_rl.set_defaults(func=_bench_rl_env)
    # timing diagnostics (for a GPU): where the time of the kernels goes
    p_fkb = bench_sub.add_parser(
        "fk-breakdown", help="fk / jacobian: compute and assembly kernels timed apart (GPU)"
    )
    p_fkp = bench_sub.add_parser(
        "fk-pallas", help="the Pallas fk / jacobian kernels at one setting against XLA (GPU)"
    )
    for p in (p_fkb, p_fkp):
        p.add_argument("--batch", type=_positive_int, default=10**7, help="poses (default 1e7)")
        p.add_argument("--robot", default="edo", help="robot name; default edo")
    p_fkp.add_argument("--block", default="auto", help="poses per program, or auto (by tile)")
    p_fkp.add_argument("--warps", type=_positive_int, default=4, help="warps per program")
    p_fkp.add_argument(
        "--qload", choices=("scalar", "tile"), default="scalar", help="how a program reads q"
    )
    p_grb = bench_sub.add_parser(
        "grasp-breakdown", help="antipodal scorer: per-point stages, pairs and top-k timed (GPU)"
    )
    p_grb.add_argument("--contours", type=_positive_int, default=1024, help="default 1024")
    p_grb.add_argument("--points", type=_positive_int, default=512, help="default 512")
    for p in (p_fkb, p_fkp, p_grb):
        p.add_argument("--out", help="also write the rows as JSON here")
        p.set_defaults(func=_bench_diagnostic)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
