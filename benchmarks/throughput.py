"""Throughput benchmark: gradient updates/s of SFSACLoss vs TorchRL's SACLoss vs a hand-written SAC,
matmul peak fraction at hidden 1024, and env / collector steps per second.

    python benchmarks/throughput.py                  # everything, writes docs/results/throughput.md
    python benchmarks/throughput.py --quick          # fewer repeats (a smoke test, ~1 min)
    python benchmarks/throughput.py --no-compile     # skip the torch.compile section

All three updates do the same work on the same batch (256 transitions): twin critic
regression on a soft TD target, the reparameterised actor loss, the temperature loss,
Adam steps and a soft target update (tau 0.005). Sizes are equal: actor
``[obs + goal, h, h, 2 * act]``, critics ``[obs + act + goal, h, h, out]`` with ``out = 1``
for SAC and ``D + 1`` for ACSF (successor features plus the separate entropy component,
the recipe default). Implementations are timed interleaved (round-robin, rotating order)
in this one process, so a slow-down of the machine hits all of them alike and the ratios
stay comparable even when the absolute numbers move.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import itertools

import torch
from tensordict import TensorDict
from torch import nn

ROOT = Path(__file__).resolve().parents[1]
BATCH = 256
TAU, GAMMA, LR = 0.005, 0.99, 3e-4
# (name, observation, goal, action) input sizes of the two benchmarks
ENVS = {"reacher": (8, 2, 2), "metaworld": (36, 5, 4)}


# ------------------------------------------------------------------------------ the three updates
def make_batch(obs: int, goal: int, act: int, d: int) -> TensorDict:
    """One random batch with every key both losses read."""
    g = torch.Generator().manual_seed(0)

    def rand(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=g)

    zeros = torch.zeros(BATCH, 1, dtype=torch.bool)
    return TensorDict(
        {
            "observation": rand(BATCH, obs),
            "goal": rand(BATCH, goal),
            "action": torch.rand(BATCH, act, generator=g) * 2 - 1,
            "task_weights": rand(BATCH, d),
            "next": {
                "observation": rand(BATCH, obs),
                "goal": rand(BATCH, goal),
                "reward": rand(BATCH, 1),
                "features": rand(BATCH, d),
                "done": zeros.clone(),
                "terminated": zeros.clone(),
            },
        },
        batch_size=[BATCH],
    )


def torchrl_update(
    agent: str, obs: int, goal: int, act: int, d: int, hidden: int, *, vmap: bool = True
) -> Callable:
    """The recipe's update (one Adam over the loss module, ``sum(loss_*)``, ``SoftUpdate``).

    ``vmap=False`` runs the twin critics in a Python loop (``deactivate_vmap=True``).
    """
    from tensordict.nn import TensorDictModule
    from torchrl.modules import MLP
    from torchrl.objectives import SACLoss, SoftUpdate

    from acsf_torchrl.modules import SuccessorFeatureNet, make_actor
    from acsf_torchrl.objectives import SFSACLoss

    cells = [hidden, hidden]
    actor = make_actor(obs, goal, action_dim=act, num_cells=cells)
    if agent == "sfsac":
        psi = SuccessorFeatureNet(obs, act, goal, d, num_cells=cells, entropy_component=True)
        # w read from the batch: the loss machinery alone, no w network on top
        loss = SFSACLoss(
            actor, psi, twin_rule="feature_mean", entropy_in="separate", deactivate_vmap=not vmap
        )
    else:
        q = TensorDictModule(
            MLP(in_features=obs + act + goal, out_features=1, num_cells=cells),
            in_keys=["observation", "action", "goal"],
            out_keys=["state_action_value"],
        )
        loss = SACLoss(actor, q, num_qvalue_nets=2, loss_function="l2", deactivate_vmap=not vmap)
    loss.make_value_estimator(gamma=GAMMA)
    updater = SoftUpdate(loss, tau=TAU)
    optimizer = torch.optim.Adam(loss.parameters(), lr=LR)
    batch = make_batch(obs, goal, act, d)

    def update() -> torch.Tensor:
        out = loss(batch)
        total = sum(v for k, v in out.items() if k.startswith("loss_"))
        optimizer.zero_grad(set_to_none=True)
        total.backward()
        optimizer.step()
        updater.step()
        return total.detach()

    return update


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class CleanActor(nn.Module):
    """CleanRL's SAC actor: tanh-squashed Gaussian, log-std squashed into [-5, 2]."""

    def __init__(self, inp: int, act: int, hidden: int) -> None:
        super().__init__()
        self.net = _mlp([inp, hidden, hidden, 2 * act])

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.net(x).chunk(2, -1)
        log_std = -5 + 3.5 * (torch.tanh(log_std) + 1)
        std = log_std.exp()
        x_t = mean + std * torch.randn_like(mean)
        y_t = torch.tanh(x_t)
        log_prob = (
            -0.5 * ((x_t - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
        ) - torch.log(1 - y_t.pow(2) + 1e-6)
        return y_t, log_prob.sum(-1, keepdim=True)


def cleanrl_update(obs: int, goal: int, act: int, hidden: int) -> Callable:
    """A plain PyTorch SAC update in CleanRL's shape (``sac_continuous_action.py``), actor every step."""
    actor = CleanActor(obs + goal, act, hidden)
    qf1, qf2 = (_mlp([obs + act + goal, hidden, hidden, 1]) for _ in range(2))
    qf1_t, qf2_t = (_mlp([obs + act + goal, hidden, hidden, 1]) for _ in range(2))
    qf1_t.load_state_dict(qf1.state_dict())
    qf2_t.load_state_dict(qf2.state_dict())
    log_alpha = torch.zeros(1, requires_grad=True)
    target_entropy = -float(act)
    q_opt = torch.optim.Adam([*qf1.parameters(), *qf2.parameters()], lr=LR)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=LR)
    alpha_opt = torch.optim.Adam([log_alpha], lr=LR)
    sources = [*qf1.parameters(), *qf2.parameters()]
    targets = [*qf1_t.parameters(), *qf2_t.parameters()]
    b = make_batch(obs, goal, act, 1)
    s, g, a = b["observation"], b["goal"], b["action"]
    s2, r, term = b["next", "observation"], b["next", "reward"], b["next", "terminated"].float()
    sg, s2g = torch.cat([s, g], -1), torch.cat([s2, g], -1)

    def update() -> torch.Tensor:
        alpha = log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = actor(s2g)
            x2 = torch.cat([s2, a2, g], -1)
            min_q = torch.min(qf1_t(x2), qf2_t(x2)) - alpha * logp2
            y = r + (1 - term) * GAMMA * min_q
        x = torch.cat([s, a, g], -1)
        qf_loss = nn.functional.mse_loss(qf1(x), y) + nn.functional.mse_loss(qf2(x), y)
        q_opt.zero_grad(set_to_none=True)
        qf_loss.backward()
        q_opt.step()

        pi, logp = actor(sg)
        xp = torch.cat([s, pi, g], -1)
        actor_loss = (alpha * logp - torch.min(qf1(xp), qf2(xp))).mean()
        actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        actor_opt.step()

        alpha_loss = (-log_alpha.exp() * (logp.detach() + target_entropy)).mean()
        alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        alpha_opt.step()
        with torch.no_grad():
            for tp, p in zip(targets, sources, strict=True):
                tp.lerp_(p, TAU)
        return qf_loss.detach()

    return update


def make_updates(obs: int, goal: int, act: int, d: int, hidden: int) -> dict[str, Callable]:
    return {
        "SACLoss": torchrl_update("sac", obs, goal, act, d, hidden),
        "SFSACLoss": torchrl_update("sfsac", obs, goal, act, d, hidden),
        "hand-written": cleanrl_update(obs, goal, act, hidden),
    }


def update_flops(obs: int, goal: int, act: int, d: int, hidden: int, *, sf: bool) -> int:
    """Multiply-adds x2 of one update, counted from the layer sizes.

    Forward of an MLP costs ``2 * sum(in * out)`` per sample; a backward with parameter
    gradients twice that, a backward to the inputs only once that. One SAC update runs the
    actor on s' and s (forward, and backward on s), the twin target critics on s', the
    twin critics on s (forward + full backward) and on (s, pi(s)) (forward + backward to
    the action): ``4 A + 12 Q`` forwards.
    """

    def fwd(sizes: list[int]) -> int:
        return 2 * sum(a * b for a, b in itertools.pairwise(sizes))

    actor = fwd([obs + goal, hidden, hidden, 2 * act])
    critic = fwd([obs + act + goal, hidden, hidden, (d + 1) if sf else 1])
    return BATCH * (4 * actor + 12 * critic)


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
BATCHED = (8, 32)  # num_envs of the batched reacher rows (chunk must be a multiple)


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
    fns: dict[str, Callable] = {"SACLoss": eager["SACLoss"]}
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
    return result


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


# ------------------------------------------------------------------------------ report
def machine() -> list[str]:
    model = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return [
        f"- CPU: {model}, nproc {os.cpu_count()}, {platform.machine()}, {platform.system()}",
        f"- torch {torch.__version__}, torch threads {torch.get_num_threads()} (set to 1: on this"
        f" shared 2-core machine more threads oversubscribe the cores, see the threads section),"
        f" Python {platform.python_version()}",
    ]


def fmt_rate(s: dict[str, float]) -> str:
    return f"{s['median']:.1f} [{s['min']:.1f}–{s['max']:.1f}]"


def write_report(res: dict, out: Path) -> None:
    lines = [
        "# Throughput",
        "",
        "Written by `benchmarks/throughput.py` (`--report-only` rewrites it from the raw JSON).",
        "",
        "## Machine",
        "",
        *res["machine"],
    ]
    for name, meta in res.get("sections", {}).items():
        lines.append(
            f"- section `{name}` measured {meta['at']} in {meta['wall_s'] / 60:.1f} min, load average "
            f"at its start {', '.join(map(str, meta['load']))}"
            + (f". {meta['note']}" if meta["note"] else "")
        )
    lines += [
        "",
        "## Gradient updates per second (eager)",
        "",
        "Batch 256, Adam, soft target update every update, actor every update, twin critics.",
        "`SACLoss` = TorchRL's loss as the recipe uses it; `SFSACLoss` = ours (`twin_rule=feature_mean`,",
        "`entropy_in=separate`, so the critic has `D + 1` outputs; `w` read from the batch);",
        "`hand-written` = CleanRL-shaped plain PyTorch (three Adams, separate critic and actor",
        "backward passes, as CleanRL its actor backward also fills the critics' gradients, which",
        "are then discarded; `lerp_` target update). Cells: median [min–max] over interleaved repeats",
        f"({res['repeats']} repeats); ratio = median / median of `SACLoss` in the same row. Rows ran",
        "one after the other while the machine's load changed: compare within a row, not across.",
        "",
        "| env | hidden | D | SACLoss | SFSACLoss | hand-written | SFSAC / SAC | hand-written / SAC |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in res["updates"]:
        r = row["rates"]
        base = r["SACLoss"]["median"]
        lines.append(
            f"| {row['env']} | {row['hidden']} | {row['d']} | {fmt_rate(r['SACLoss'])} | "
            f"{fmt_rate(r['SFSACLoss'])} | {fmt_rate(r['hand-written'])} | "
            f"{r['SFSACLoss']['median'] / base:.2f} | {r['hand-written']['median'] / base:.2f} |"
        )
    lines += ["", "## torch.compile of the whole update", ""]
    lines += [
        "`torch.compile(update)` (default mode, inductor on CPU) of the full update (loss, backward,",
        "optimizer step, target update), each configuration in a fresh process next to eager `SACLoss`.",
        "Warm-up times depend on inductor's on-disk cache (`/tmp/torchinductor_<user>`), which",
        "persists between runs: a first, cold compile is slower than what a rerun shows.",
        "",
    ]
    for row in res["compile"]:
        head = f"- {row['env']}, hidden {row['hidden']}, D {row['d']}: "
        if "failed" in row:
            lines.append(head + row["failed"])
            continue
        r = row["rates"]
        base = r["SACLoss"]["median"]
        parts = [
            f"{n} {fmt_rate(s)} ({s['median'] / base:.2f}x eager SACLoss)"
            for n, s in r.items()
            if n != "SACLoss"
        ]
        lines.append(
            head + f"eager SACLoss {fmt_rate(r['SACLoss'])} updates/s; " + "; ".join(parts)
        )
        lines.append(
            "  compile warm-up: "
            + ", ".join(f"{n} {s:.0f} s" for n, s in row["compile_s"].items())
            + (f"; failed: {row['errors']}" if row["errors"] else "")
        )
        for impl, breaks in row.get("graph_breaks", {}).items():
            total = sum(breaks.values())
            reasons = "; ".join(f"{n}x {r}" for r, n in breaks.items())
            lines.append(f"  graph breaks, {impl}: {total}" + (f" ({reasons})" if reasons else ""))
            if any(r.startswith("Data-dependent branching") for r in breaks):
                lines.append(
                    f"  ({impl}: a Python `if` on a tensor value, e.g. the finite-input checks in"
                    " `acsf_torchrl/objectives/_checks.py`, splits the graph, and dynamo falls back"
                    " to eager for the frames holding it, so much of the loss forward runs"
                    " uncompiled; see `TORCH_LOGS=graph_breaks`.)"
                )
    peak = res["peak"]
    best = max(peak.values())
    lines += [
        "",
        "## Fraction of the matmul peak at hidden 1024",
        "",
        "Peak: plain float32 matmuls in the same run, 1 thread: "
        + ", ".join(f"{k} {v:.1f} GFLOP/s" for k, v in peak.items())
        + f"; the larger ({best:.1f}) is the peak below. FLOPs per update from the layer sizes",
        "(`update_flops`: `4 A + 12 Q` forward passes of the actor A and one critic Q, batch 256).",
        "",
        "| env | D | impl | GFLOP / update | updates/s | GFLOP/s | fraction of peak |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in res["updates"]:
        if row["hidden"] != 1024:
            continue
        obs, goal, act = ENVS[row["env"]]
        for impl, s in row["rates"].items():
            flops = update_flops(obs, goal, act, row["d"], 1024, sf=impl == "SFSACLoss")
            gflops = flops * s["median"] / 1e9
            lines.append(
                f"| {row['env']} | {row['d']} | {impl} | {flops / 1e9:.2f} | {s['median']:.2f} | "
                f"{gflops:.1f} | {gflops / best:.0%} |"
            )
    lines += [
        "",
        "## Env steps per second",
        "",
        f"Random actions, {res['env_steps']} frames each in calls of {res.get('env_chunk', 200)}, "
        "interleaved round-robin;",
        "frame_skip 2 (two 0.02 s physics steps per env step) everywhere; each rollout call starts",
        "with a reset, and our env also resets every 100 steps. Cells: median [min–max] over calls.",
        "`num_envs=N` rows: one batched env stepping N physics per step call (a frame is one",
        "env's step; its rollouts take the same number of steps, N times the frames), so",
        "TorchRL's per-step cost is paid once per N frames.",
        "",
        "| what | steps/s | vs raw physics (medians) |",
        "|---|---|---|",
    ]
    raw = res["env"]["raw dm_control physics (2 physics steps)"]["steps_per_s"]
    for name, s in res["env"].items():
        if "error" in s:
            lines.append(f"| {name} | {s['error']} | |")
        else:
            cell = f"{s['steps_per_s']:.0f}"
            if "min" in s:
                cell += f" [{s['min']:.0f}–{s['max']:.0f}]"
            if name.startswith("raw"):
                ratio = "1x (reference)"
            elif name.startswith("Meta-World"):  # other physics: no reacher reference
                ratio = "–"
            else:
                ratio = f"{raw / s['steps_per_s']:.1f}x slower"
            lines.append(f"| {name} | {cell} | {ratio} |")
    if "vmap" in res:
        lines += [
            "",
            "## Twin critics: vmap vs a Python loop",
            "",
            "Reacher sizes, D = 4; `(loop)` = `deactivate_vmap=True`. Median [min–max] updates/s,",
            "interleaved; ratio to vmapped `SACLoss` of the same row.",
            "",
            "| hidden | SACLoss | SACLoss (loop) | SFSACLoss | SFSACLoss (loop) |",
            "|---|---|---|---|---|",
        ]
        for row in res["vmap"]:
            r = row["rates"]
            base = r["SACLoss"]["median"]
            cells = [
                f"{fmt_rate(r[n])} ({r[n]['median'] / base:.2f})"
                for n in ("SACLoss", "SACLoss (loop)", "SFSACLoss", "SFSACLoss (loop)")
            ]
            lines.append(f"| {row['hidden']} | " + " | ".join(cells) + " |")
    if "threads" in res:
        lines += [
            "",
            "## Threads",
            "",
            "Calls per second at 1 and 2 torch threads, interleaved (median [min–max]); what",
            "`torch.set_num_threads(1)` in the recipes and here is based on.",
            "",
            "| what | calls/s |",
            "|---|---|",
            *(f"| {n} | {fmt_rate(v)} |" for n, v in res["threads"].items()),
        ]
    lines += ["", "## Targets of issue 7 vs reached", "", *targets(res), ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")


def targets(res: dict) -> list[str]:
    ratios = [
        r["rates"]["SFSACLoss"]["median"] / r["rates"]["SACLoss"]["median"] for r in res["updates"]
    ]
    lines = [
        f"- `SFSACLoss` at least as fast as `SACLoss` at equal sizes: SFSAC / SAC ranges "
        f"{min(ratios):.2f}–{max(ratios):.2f} over the {len(ratios)} configurations, median "
        f"{statistics.median(ratios):.2f} "
        f"({'met' if min(ratios) >= 0.95 else 'not met everywhere'} within the noise: 5% counts"
        " as equal, the min–max spread of a cell is often wider)."
    ]
    for row in res.get("vmap", []):
        r = row["rates"]
        lines.append(
            f"  At hidden {row['hidden']} the twins in a Python loop instead of vmap run "
            f"{r['SACLoss (loop)']['median'] / r['SACLoss']['median']:.2f}x (SACLoss) and "
            f"{r['SFSACLoss (loop)']['median'] / r['SFSACLoss']['median']:.2f}x (SFSACLoss) "
            "as fast on this CPU (the issue expected vmap to help)."
        )
    c256 = [r for r in res["compile"] if r["hidden"] == 256 and "rates" in r]
    if c256:
        r = c256[0]["rates"]
        if "SFSACLoss compiled" in r:
            x = r["SFSACLoss compiled"]["median"] / r["SACLoss"]["median"]
            lines.append(
                f"- compiled `SFSACLoss` at least 1.3x eager `SACLoss` at hidden 256: {x:.2f}x "
                f"({'met' if x >= 1.3 else 'not met'})."
            )
        else:
            lines.append(
                "- compiled `SFSACLoss` >= 1.3x `SACLoss` at hidden 256: compile failed (see above)."
            )
    else:
        lines.append(
            "- compiled `SFSACLoss` >= 1.3x `SACLoss` at hidden 256: not measured (see above)."
        )
    env = res["env"]
    raw = env["raw dm_control physics (2 physics steps)"]["steps_per_s"]
    suite = env["dm_control suite env (2 steps, obs dict)"]["steps_per_s"]
    ours = env["+ RewardSum + FeatureTransform (rollout)"]["steps_per_s"]
    bare = env["MultiGoalReacherEnv (rollout)"]["steps_per_s"]
    dmc = env["TorchRL DMControlEnv('reacher', 'easy', frame_skip=2) (rollout)"]["steps_per_s"]
    lines.append(
        f"- our reacher env within 2x of raw physics: bare env {raw / bare:.1f}x, with the "
        f"recipe's transforms {raw / ours:.1f}x slower than raw physics steps "
        f"({'met' if raw / ours <= 2 else 'not met'}). Against dm_control's own suite env "
        f"(the likely meaning of the issue's \"raw dm_control\": TorchRL's `DMControlEnv` is "
        f"{suite / dmc:.1f}x slower than it here, the issue quotes ~6x) ours is "
        f"{suite / bare:.1f}x slower bare and {suite / ours:.1f}x with the transforms; "
        f"`DMControlEnv` is {raw / dmc:.1f}x slower than raw physics. The physics is ~"
        f"{1e6 / raw:.0f} us of a ~{1e6 / bare:.0f} us env step: the rest is TorchRL's per-step"
        " machinery (spec checks, tensordict building, `step_mdp`) and ours."
    )
    batched = {
        n: env[k]["steps_per_s"]
        for n in BATCHED
        if "steps_per_s"
        in env.get(k := f"MultiGoalReacherEnv num_envs={n} (rollout, frames/s)", {})
    }
    if batched:
        n, best = max(batched.items(), key=lambda kv: kv[1])
        full = env.get(f"+ RewardSum + FeatureTransform num_envs={n} (rollout, frames/s)", {})
        lines.append(
            "  Batched (`num_envs=N`, one step call for N physics): "
            + ", ".join(f"N={k} {raw / v:.1f}x" for k, v in batched.items())
            + " slower than raw physics per frame"
            + (f", {raw / full['steps_per_s']:.1f}x with the transforms at N={n}" if full else "")
            + f" ({'met' if raw / best <= 2 else 'not met'} at N={n})."
        )
    return lines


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


SECTIONS = ("updates", "env", "compile", "threads", "vmap")
SECTION_FNS = {
    "updates": _updates_section,
    "env": _env_section,
    "compile": _compile_section,
    "threads": _threads_section,
    "vmap": _vmap_section,
}


if __name__ == "__main__":
    main()
