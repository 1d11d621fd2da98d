"""Throughput benchmark: gradient updates/s of SFSACLoss vs TorchRL's SACLoss vs a hand-written SAC,
matmul peak fraction at hidden 1024, env / collector steps per second, and the recipe's whole
training loop vs a plain PyTorch loop in frames per second (issue 17).

    python benchmarks/throughput.py                  # everything, writes docs/results/throughput.md
    python benchmarks/throughput.py --quick          # fewer repeats (a smoke test, ~1 min)
    python benchmarks/throughput.py --no-compile     # skip the torch.compile section

All three updates do the same work on the same batch (256 transitions): twin critic
regression on a soft TD target, the reparameterised actor loss, the temperature loss,
Adam steps and a soft target update (tau 0.005). Sizes are equal (ReLU in every network):
actor ``[obs + goal, h, h, 2 * act]``, critics ``[obs + act + goal, h, h, out]`` with ``out = 1``
for SAC and ``D + 1`` for ACSF (successor features plus the separate entropy component,
the recipe default). Implementations are timed interleaved (round-robin, rotating order)
in this one process, so a slow-down of the machine hits all of them alike and the ratios
stay comparable even when the absolute numbers move.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import torch

# the update builders and the report live beside this script (benchmarks/ is sys.path[0])
from throughput_report import PLAIN, PLAIN_FUSED, machine, write_report
from throughput_updates import BATCH, BATCHED, ENVS, make_updates, torchrl_update

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------------------ timing
def interleaved(
    fns: dict[str, Callable], *, repeats: int, inner: int, warmup: int
) -> dict[str, list[float]]:
    """Calls/s of each function, ``repeats`` rounds of ``inner`` calls, round-robin, rotating order."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    names = list(fns)
    rates: dict[str, list[float]] = {n: [] for n in names}
    for r in range(repeats):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            fn = fns[name]
            start = time.perf_counter()
            for _ in range(inner):
                fn()
            rates[name].append(inner / (time.perf_counter() - start))
    return rates


def summary(rates: list[float]) -> dict[str, float]:
    return {"median": statistics.median(rates), "min": min(rates), "max": max(rates)}


# ------------------------------------------------------------------------------ matmul peak
def matmul_peak(seconds: float = 2.0) -> dict[str, float]:
    """GFLOP/s of plain float32 matmuls (the hidden-1024 layer shape and a large square one)."""
    out = {}
    for name, (m, k, n) in {
        "256x1024x1024": (256, 1024, 1024),
        "2048^3": (2048, 2048, 2048),
    }.items():
        a, b = torch.randn(m, k), torch.randn(k, n)
        for _ in range(3):
            a @ b
        calls, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            a @ b
            calls += 1
        out[name] = 2 * m * k * n * calls / (time.perf_counter() - start) / 1e9
    return out


# ------------------------------------------------------------------------------ env steps
def env_rates(steps: int, chunk: int = 256) -> dict[str, dict[str, float]]:
    """Env steps/s (frame_skip 2 everywhere, random actions) and collector frames/s.

    Every candidate does ``chunk`` steps per call; the calls are interleaved round-robin
    (``steps // chunk`` rounds), so a change of machine load hits all of them alike.
    """
    import numpy as np
    from dm_control import suite
    from dm_control.suite import reacher as dm_reacher
    from torchrl.collectors import Collector
    from torchrl.envs import Compose, DMControlEnv, RewardSum, TransformedEnv

    from acsf_torchrl.envs import FeatureTransform, make_multigoal_reacher
    from acsf_torchrl.modules import ReacherL2Features, make_actor

    actions = np.random.default_rng(0).uniform(-1, 1, size=(chunk, 2))
    physics = dm_reacher.Physics.from_xml_string(*dm_reacher.get_model_and_assets())

    def raw_physics() -> None:
        for a in actions:
            physics.set_control(a)
            physics.step()
            physics.step()

    suite_env = suite.load("reacher", "easy", task_kwargs={"random": 0})
    suite_env.reset()

    def suite_steps() -> None:
        for a in actions:  # this env steps 1 physics step per step: 2 make one env step
            for _ in range(2):
                if suite_env.step(a).last():
                    suite_env.reset()

    frames: dict[str, int] = {}  # frames per call where not ``chunk`` (batched envs)

    def rollout(env) -> Callable:
        # chunk steps a call, each call starting with a reset: a batched env makes N frames a
        # step, so it resets as often per frame as the unbatched one
        env.set_seed(0)
        return lambda: env.rollout(chunk, break_when_any_done=False)

    def reacher(*transforms, num_envs: int | None = None) -> TransformedEnv:
        env = make_multigoal_reacher("train", seed=0, frame_skip=2, num_envs=num_envs)
        return TransformedEnv(env, Compose(*transforms)) if transforms else env

    def collect(policy, num_envs: int | None = None) -> Callable:
        collector = Collector(
            reacher(RewardSum(), FeatureTransform(ReacherL2Features()), num_envs=num_envs),
            policy,
            frames_per_batch=chunk,
            total_frames=-1,  # endless: one batch per call
            auto_register_policy_transforms=False,
        )
        it = iter(collector)
        collectors.append(collector)
        return lambda: next(it)

    collectors: list = []
    dmc = DMControlEnv("reacher", "easy", frame_skip=2)
    fns = {
        "raw dm_control physics (2 physics steps)": raw_physics,
        "dm_control suite env (2 steps, obs dict)": suite_steps,
        "MultiGoalReacherEnv (rollout)": rollout(reacher()),
        "+ RewardSum only (rollout)": rollout(reacher(RewardSum())),
        "+ FeatureTransform only (rollout)": rollout(
            reacher(FeatureTransform(ReacherL2Features()))
        ),
        "+ RewardSum + FeatureTransform (rollout)": rollout(
            reacher(RewardSum(), FeatureTransform(ReacherL2Features()))
        ),
        "TorchRL DMControlEnv('reacher', 'easy', frame_skip=2) (rollout)": rollout(dmc),
        "Collector, random policy (frames/s)": collect(None),
        "Collector, actor hidden 256 (frames/s)": collect(
            make_actor(8, 2, action_dim=2, num_cells=[256, 256])
        ),
    }
    # batched: N physics per step call, TorchRL's per-step cost paid once per N frames
    for n in BATCHED:
        name = f"MultiGoalReacherEnv num_envs={n} (rollout, frames/s)"
        fns[name], frames[name] = rollout(reacher(num_envs=n)), chunk * n
    n = BATCHED[-1]
    name = f"+ RewardSum + FeatureTransform num_envs={n} (rollout, frames/s)"
    fns[name] = rollout(reacher(RewardSum(), FeatureTransform(ReacherL2Features()), num_envs=n))
    frames[name] = chunk * n
    # the collector's batch stays chunk frames ([N, chunk / N])
    fns[f"Collector, actor hidden 256, num_envs={n} (frames/s)"] = collect(
        make_actor(8, 2, action_dim=2, num_cells=[256, 256]), num_envs=n
    )
    try:
        from acsf_torchrl.envs import make_metaworld

        fns["Meta-World reach + door-close (rollout)"] = rollout(make_metaworld())
        mw_error = None
    except Exception as err:  # Meta-World is optional here: say why it is missing
        mw_error = f"{type(err).__name__}: {err}"
    rates = interleaved(fns, repeats=max(steps // chunk, 3), inner=1, warmup=1)
    out: dict[str, dict[str, float]] = {}
    for name, r in rates.items():
        stats = {k: v * frames.get(name, chunk) for k, v in summary(r).items()}
        out[name] = {"steps_per_s": stats["median"], **stats}
    if mw_error is not None:
        out["Meta-World reach + door-close (rollout)"] = {"error": mw_error}
    for collector in collectors:
        collector.shutdown()
    dmc.close()
    return out


# ------------------------------------------------------------------------------ compile (child)
def compile_child(env: str, hidden: int, d: int, repeats: int, inner: int) -> dict:
    """Eager SACLoss next to the compiled updates, in a fresh process (the compile cache stays local)."""
    torch.set_num_threads(1)
    obs, goal, act = ENVS[env]
    eager = make_updates(obs, goal, act, d, hidden)
    fns: dict[str, Callable] = {"SACLoss": eager["SACLoss"], "SFSACLoss": eager["SFSACLoss"]}
    from torch._dynamo.utils import counters

    result: dict = {"compile_s": {}, "errors": {}, "graph_breaks": {}}
    for name, fn in make_updates(obs, goal, act, d, hidden).items():
        counters.clear()
        compiled = torch.compile(fn)
        start = time.perf_counter()
        try:
            for _ in range(3):  # the first calls compile (and may recompile once)
                compiled()
        except Exception as err:  # record why compile fails instead of dying
            result["errors"][name] = f"{type(err).__name__}: {str(err).splitlines()[0][:200]}"
            continue
        result["compile_s"][name] = time.perf_counter() - start
        # graph breaks explain a compiled update that is no faster: where eager code remains
        result["graph_breaks"][name] = {
            reason.splitlines()[0][:160]: n for reason, n in counters["graph_break"].items()
        }
        fns[f"{name} compiled"] = compiled
        print(f"compiled {name} in {result['compile_s'][name]:.0f}s", file=sys.stderr, flush=True)
    rates = interleaved(fns, repeats=repeats, inner=inner, warmup=2)
    result["rates"] = {n: summary(r) for n, r in rates.items()}
    # what is left for compile to remove: the share of the update spent in matmuls
    result["matmul_share"] = {n: matmul_share(fn) for n, fn in fns.items()}
    result["relu_kernel"] = relu_kernel(hidden, repeats)
    return result


def relu_kernel(hidden: int, repeats: int) -> dict:
    """Eager vs compiled ``relu(x + b)`` on one hidden layer of the vmapped twins,
    ``[2, BATCH, hidden]``: alone, and also returning the ``<= 0`` mask that a ReLU's
    backward reads (the compiled update saves it, as bool, in its fused forward kernels)."""
    x, b = torch.randn(2, BATCH, hidden), torch.randn(2, 1, hidden)

    def relu() -> torch.Tensor:
        return torch.relu(x + b)

    def relu_mask() -> tuple[torch.Tensor, torch.Tensor]:
        y = torch.relu(x + b)
        return y, y <= 0

    fns: dict[str, Callable] = {}
    for name, fn in (("relu", relu), ("relu + mask", relu_mask)):
        compiled = torch.compile(fn)
        compiled()
        fns[name], fns[f"{name} compiled"] = fn, compiled
    rates = interleaved(fns, repeats=repeats, inner=100, warmup=2)
    return {"shape": [2, BATCH, hidden], "rates": {n: summary(r) for n, r in rates.items()}}


MATMUL_OPS = ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm")


def matmul_share(fn: Callable, calls: int = 5) -> float:
    """Fraction of ``fn``'s CPU time (torch.profiler, self time) spent in matmul kernels."""
    from torch.profiler import profile

    with profile() as prof:
        for _ in range(calls):
            fn()
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    return sum(e.self_cpu_time_total for e in events if e.key in MATMUL_OPS) / total


def run_compile(env: str, hidden: int, d: int, repeats: int, inner: int, timeout: float) -> dict:
    cmd = [sys.executable, __file__, "--compile-child", f"{env},{hidden},{d},{repeats},{inner}"]
    envvars = {
        **os.environ,
        "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
    }
    start = time.perf_counter()
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, timeout=timeout, env=envvars, check=False
        )
    except subprocess.TimeoutExpired:
        return {"failed": f"did not finish within {timeout:.0f} s (compile warm-up too slow here)"}
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["?"]
        return {"failed": f"exit {proc.returncode}: {tail[0][:200]}"}
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["wall_s"] = time.perf_counter() - start
    return result


# ------------------------------------------------------------------------------ main
def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="few repeats (smoke test)")
    parser.add_argument(
        "--sections",
        default=",".join(SECTIONS),
        help="what to measure, e.g. env or updates,env (the rest is kept from the last run's JSON)",
    )
    parser.add_argument(
        "--report-only", action="store_true", help="rewrite the page from the last run's JSON"
    )
    parser.add_argument(
        "--compile-timeout", type=float, default=420.0, help="seconds per compile child"
    )
    parser.add_argument(
        "--note", default="", help="what else ran meanwhile (shown with the sections measured)"
    )
    parser.add_argument(
        "--loop-rounds", type=int, default=3, help="interleaved rounds of the loop section"
    )
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "throughput.md")
    parser.add_argument("--compile-child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.compile_child:
        env, hidden, d, repeats, inner = args.compile_child.split(",")
        print(json.dumps(compile_child(env, int(hidden), int(d), int(repeats), int(inner))))
        return

    raw = ROOT / "benchmarks" / "runs" / "throughput.json"  # the raw numbers, not committed
    sections = set(args.sections.split(","))
    if not sections <= set(SECTIONS):
        parser.error(f"--sections takes a comma-separated subset of {SECTIONS}")
    partial = args.report_only or sections != set(SECTIONS)
    if partial and not raw.is_file():
        parser.error(f"{raw} is missing: run all sections once first")
    res: dict = json.loads(raw.read_text()) if partial else {}
    if args.report_only:
        write_report(res, args.out)
        print(f"wrote {args.out} from {raw}")
        return
    torch.set_num_threads(1)  # see machine(): more threads are much slower here
    torch.manual_seed(0)
    repeats = 3 if args.quick else 5
    if not partial or "machine" not in res:  # the sections kept were measured there
        res["machine"] = machine()
    res.setdefault("sections", {})
    for name in (n for n in SECTIONS if n in sections):
        t0, load = time.perf_counter(), os.getloadavg()
        res.update(SECTION_FNS[name](args, repeats))
        res["sections"][name] = {
            "at": time.strftime("%Y-%m-%d %H:%M"),
            "load": [round(x, 1) for x in load],
            "wall_s": round(time.perf_counter() - t0),
            "note": args.note,
            "cpu": machine()[0],  # this section's machine, where it is not the page's
        }
    raw.parent.mkdir(parents=True, exist_ok=True)
    raw.write_text(json.dumps(res, indent=1))
    write_report(res, args.out)
    print(f"wrote {args.out}")


def _updates_section(args, repeats: int) -> dict:
    res: dict = {"repeats": repeats, "updates": []}
    res["peak"] = matmul_peak(0.5 if args.quick else 2.0)
    print(f"matmul peak {res['peak']}", flush=True)
    for env, (obs, goal, act) in ENVS.items():
        for hidden in (256, 1024):
            for d in (4, 28):
                inner = (20 if hidden == 256 else 4) // (2 if args.quick else 1)
                fns = make_updates(obs, goal, act, d, hidden)
                rates = interleaved(fns, repeats=repeats, inner=inner, warmup=3)
                row = {"env": env, "hidden": hidden, "d": d}
                row["rates"] = {n: summary(r) for n, r in rates.items()}
                res["updates"].append(row)
                print(env, hidden, d, {n: round(v["median"], 1) for n, v in row["rates"].items()})
    return res


def _env_section(args, repeats: int) -> dict:
    steps = 500 if args.quick else 3000
    chunk = 256
    res = {"env_steps": steps, "env_chunk": chunk, "env": env_rates(steps, chunk)}
    print(json.dumps(res["env"]), flush=True)
    return res


def _threads_section(args, repeats: int) -> dict:
    """A hidden-256 SACLoss update and a 256x256 matmul at 1 vs 2 torch threads, interleaved."""
    update = torchrl_update("sac", *ENVS["reacher"], 4, 256)
    a, b = torch.randn(256, 256), torch.randn(256, 256)

    def with_threads(fn: Callable, n: int) -> Callable:
        def run() -> None:
            torch.set_num_threads(n)
            fn()
            torch.set_num_threads(1)

        return run

    def matmuls() -> None:
        for _ in range(50):
            a @ b

    fns = {
        f"{what}, {n} thread{'s' * (n > 1)}": with_threads(fn, n)
        for what, fn in (("SACLoss update", update), ("50 matmuls 256^3", matmuls))
        for n in (1, 2)
    }
    rates = interleaved(fns, repeats=repeats, inner=5 if args.quick else 10, warmup=2)
    print({n: round(statistics.median(r), 1) for n, r in rates.items()}, flush=True)
    return {"threads": {n: summary(r) for n, r in rates.items()}}


def _vmap_section(args, repeats: int) -> dict:
    """Both TorchRL losses with their twin critics vmapped (default) and in a Python loop."""
    rows = []
    obs, goal, act = ENVS["reacher"]
    for hidden in (256, 1024):
        fns = {
            f"{name}{'' if vmap else ' (loop)'}": torchrl_update(
                agent, obs, goal, act, 4, hidden, vmap=vmap
            )
            for name, agent in (("SACLoss", "sac"), ("SFSACLoss", "sfsac"))
            for vmap in (True, False)
        }
        inner = (20 if hidden == 256 else 4) // (2 if args.quick else 1)
        rates = interleaved(fns, repeats=repeats, inner=inner, warmup=2)
        rows.append({"hidden": hidden, "rates": {n: summary(r) for n, r in rates.items()}})
        print(hidden, {n: round(statistics.median(r), 1) for n, r in rates.items()}, flush=True)
    return {"vmap": rows}


def _loop_section(args, repeats: int) -> dict:
    """Issue 17: the recipe's training loop vs the plain PyTorch loop, frames/s, interleaved."""
    import dataclasses

    from throughput_loops import interleaved_runs, plain_loop, recipe_run

    frames, random_frames = (400, 400) if args.quick else (1000, 1000)
    sizes = {"frames": frames, "random_frames": random_frames}
    fns = {
        PLAIN: lambda: plain_loop(
            total_frames=random_frames + frames, init_random_frames=random_frames
        ),
        PLAIN_FUSED: lambda: plain_loop(
            total_frames=random_frames + frames, init_random_frames=random_frames, fused=True
        ),
        "recipe SAC": lambda: recipe_run("sac", **sizes),
        "recipe ACSF": lambda: recipe_run("acsf", **sizes),
    }
    # the recipe's defaults (twins in one batched pass, fused Adam, 64 batches per replay
    # sample) with a sample per update instead, less fused Adam, then with batched envs (the
    # twins in a loop or vmapped: git history of the page)
    extras = (
        ("replay_buffer.batches_per_call=1",),
        ("optim.fused=false",),
        *((f"env.num_envs={n}",) for n in LOOP_NUM_ENVS),
    )
    for extra in extras:
        for agent in ("sac", "acsf"):
            name = f"recipe {agent.upper()}, " + " ".join(extra)
            fns[name] = lambda agent=agent, o=extra: recipe_run(agent, **sizes, extra=o)
    runs = interleaved_runs(fns, rounds=2 if args.quick else args.loop_rounds)
    return {
        "loop": {
            **sizes,
            "runs": {name: [dataclasses.asdict(t) for t in ts] for name, ts in runs.items()},
        }
    }


def _compile_section(args, repeats: int) -> dict:
    rows = []
    # hidden 256 only: there Python overhead dominates; at 1024 matmuls do (and each
    # compile warm-up takes minutes on this CPU)
    for env, hidden, d in (("reacher", 256, 4),):
        row = {"env": env, "hidden": hidden, "d": d}
        row.update(run_compile(env, hidden, d, repeats, 20, args.compile_timeout))
        rows.append(row)
        print(json.dumps(row), flush=True)
    return {"compile": rows}


LOOP_NUM_ENVS = (40,)  # batched reacher envs of the loop section (200 frames per batch)
SECTIONS = ("updates", "env", "compile", "threads", "vmap", "loop")
SECTION_FNS = {
    "updates": _updates_section,
    "env": _env_section,
    "compile": _compile_section,
    "threads": _threads_section,
    "vmap": _vmap_section,
    "loop": _loop_section,
}


if __name__ == "__main__":
    main()
