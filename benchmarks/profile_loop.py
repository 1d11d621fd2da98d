"""Profile of issue 17: where each millisecond of a recipe iteration goes, against the plain loop.

    python benchmarks/profile_loop.py                 # writes docs/results/profile.md
    python benchmarks/profile_loop.py --frames 400    # shorter (a smoke test)
    python benchmarks/profile_loop.py --before /tmp/before --before-label 4b263ba
                                                      # also time that checkout's recipe
    python benchmarks/profile_loop.py --report-only   # the page from benchmarks/runs/profile_loop.json

Runs ``recipes/multigoal_reacher.py``'s training loop (:func:`acsf_torchrl.training.loop.train`,
in this process, agents SAC and ACSF) and the hand-written loop at equal sizes (both in
``throughput_loops.py``: hidden 256x256, batch 256, UTD 1, no layer norm, 1 torch thread). Each run collects ``--random-frames`` uniformly random frames, then ``--frames`` frames
with an update each; the runs are interleaved (round-robin, rotating order, ``--rounds``
rounds) so a change of the machine's load hits each alike. The loops time themselves per
phase (:class:`~acsf_torchrl.training.loop.LoopTimes`: collect, extend, sample, update, log),
evaluation and checkpoints left out. A second, shorter pass of each under ``torch.profiler``
splits every phase into the operators it spends its time in.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import torch
from profile_changes import changes_one_by_one
from throughput_loops import (
    EQUAL_SIZES,
    interleaved_runs,
    plain_loop,
    recipe_overrides,
    recipe_run,
)
from throughput_report import machine

from acsf_torchrl.training.loop import LoopTimes

ROOT = Path(__file__).resolve().parents[1]

LOOP_PHASES = ("collect", "extend", "sample", "update", "log")
RAW = ROOT / "benchmarks" / "runs" / "profile_loop.json"  # the raw numbers (committed)
LEARNING = "loop/learning/"  # the profiler regions of LoopTimes' learning stage


def candidates(frames: int, random_frames: int) -> dict[str, Callable[[], LoopTimes]]:
    sizes = {"frames": frames, "random_frames": random_frames}
    return {
        "plain PyTorch SAC": lambda: plain_loop(
            total_frames=random_frames + frames, init_random_frames=random_frames
        ),
        "recipe SAC": lambda: recipe_run("sac", **sizes),
        "recipe ACSF": lambda: recipe_run("acsf", **sizes),
    }


# run in a child process with a checkout on PYTHONPATH: the recipe script, with a timestamp
# at each collector batch's log call (the loop's one per batch, in every version of the loop)
STAMP_CHILD = """
import json, runpy, sys, time
from acsf_torchrl.training import records
stamps, log_metrics = [], records.log_metrics
def stamped(logger, metrics, step):
    log_metrics(logger, metrics, step)
    if not any(k.startswith("eval/") for k in metrics):
        stamps.append((step, time.perf_counter()))
records.log_metrics = stamped
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
print("STAMPS", json.dumps(stamps))
"""


def script_ms_per_frame(checkout: Path, agent: str, *, frames: int, random_frames: int) -> float:
    """Wall ms per frame with updates of ``recipes/multigoal_reacher.py`` of ``checkout``.

    From the batches' log timestamps: the time from the batch that reached
    ``random_frames`` (the first with updates) to the last one, over the frames between.
    """
    with tempfile.TemporaryDirectory() as tmp:
        overrides = recipe_overrides(
            agent, Path(tmp) / "run", frames=frames, random_frames=random_frames
        )
        env = {**os.environ, "PYTHONPATH": str(checkout), "RL_WARNINGS": "False"}
        script = str(checkout / "recipes" / "multigoal_reacher.py")
        cmd = [sys.executable, "-c", STAMP_CHILD, script, *overrides]  # `-c`: cwd first on the path
        proc = subprocess.run(
            cmd, env=env, cwd=checkout, check=True, capture_output=True, text=True
        )
    line = next(x for x in proc.stdout.splitlines() if x.startswith("STAMPS "))
    stamps = dict(json.loads(line[len("STAMPS ") :]))
    end = random_frames + frames
    return 1000 * (stamps[end] - stamps[random_frames]) / (end - random_frames)


def before_after(before: Path, args: argparse.Namespace) -> dict[str, dict[str, list[float]]]:
    """Ms per frame with updates of the recipe script of ``before`` and of this checkout,
    timed alike (:func:`script_ms_per_frame`), interleaved."""
    out: dict[str, dict[str, list[float]]] = {}
    checkouts = {"before": before, "after": ROOT}
    sizes = {"frames": args.frames, "random_frames": args.random_frames}
    for r in range(args.rounds):
        for agent in ("sac", "acsf"):
            for name in list(checkouts)[r % 2 :] + list(checkouts)[: r % 2]:
                ms = script_ms_per_frame(checkouts[name], agent, **sizes)
                out.setdefault(agent, {}).setdefault(name, []).append(ms)
                print(f"round {r}: {agent} {name} {ms:.2f} ms per frame", flush=True)
    return out


def ms_per_frame(times: LoopTimes, phase: str) -> float:
    return 1000 * times.learning[phase] / times.learning_frames


def operator_profile(fn: Callable[[], LoopTimes]) -> dict[str, dict[str, float]]:
    """``{phase: {operator: self CPU ms per learning frame}}`` of one run under torch.profiler.

    Each operator's self time goes to the ``loop/learning/<phase>`` region it ran in; the
    phase's wall ms per frame of the same (profiled) run is under ``"(wall)"``.
    """
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        times = fn()
    per_phase: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    region_of: dict[int, str | None] = {}  # event id -> its learning-stage phase (memo)

    def phase(event) -> str | None:
        path = []
        while event is not None and id(event) not in region_of:
            if event.name.startswith("loop/"):
                found = event.name.split("/")[2] if event.name.startswith(LEARNING) else None
                region_of[id(event)] = found
                break
            path.append(event)
            event = event.cpu_parent
        found = region_of.get(id(event)) if event is not None else None
        for e in path:
            region_of[id(e)] = found
        return found

    for event in prof.events():
        if not event.name.startswith("loop/") and (name := phase(event)) is not None:
            per_phase[name][event.name] += event.self_cpu_time_total / 1000
    frames = times.learning_frames
    out = {p: {k: v / frames for k, v in ops.items()} for p, ops in per_phase.items()}
    for p in LOOP_PHASES:
        out.setdefault(p, {})["(wall)"] = 1000 * times.learning[p] / frames
    return out


def reading(runs: dict[str, list[LoopTimes]], base: str) -> list[str]:
    """Where the recipes' extra milliseconds per frame are, phase by phase, from the table."""

    def ms(name: str, phase: str) -> float:
        return statistics.median(ms_per_frame(t, phase) for t in runs[name])

    lines = [f"Per frame, against `{base}` (ms, medians; + is slower):", ""]
    for name in runs:
        if name == base:
            continue
        gaps = {p: ms(name, p) - ms(base, p) for p in LOOP_PHASES}
        total = sum(gaps.values())
        parts = ", ".join(f"{p} {g:+.2f}" for p, g in gaps.items())
        lines.append(
            f"- {name}: {total:+.2f} in all ({parts}); the update phase holds "
            f"{gaps['update'] / total:.0%} of the difference"
            if total > 0
            else f"- {name}: {total:+.2f} in all ({parts})"
        )
    return lines


# what the speed work changed and why it left the rest (behaviour, no measured numbers)
SPEED_WORK = [
    "## What the speed work changed, and what it left",
    "",
    "Changed in the loop (`acsf_torchrl/training/loop.py`, `guards.py`, `collection.py`,",
    "`soft_update.py`), all",
    "but the last bitwise neutral for learning (`tests/recipes/test_learning_pinned.py`",
    "replays the losses and evaluations recorded before it):",
    "",
    "- the finiteness guards of every update (losses and gradients, before `optimizer.step()`)",
    "  and of every collected batch test one `sum` per tensor first and run the exact",
    "  `isfinite` test only when a sum is not finite: the same verdicts, one pass over the",
    "  gradients instead of an `isfinite` tensor and its reduction per parameter; the",
    "  update's losses and gradients go through one such test (one sync, not two);",
    "- the critic target moves by `FastSoftUpdate` (`training/soft_update.py`): TorchRL's",
    "  `SoftUpdate` pairs and arithmetic, one `lerp_` per pair without its per-parameter",
    "  `.data` reads;",
    "- the collector without trajectory ids (`track_traj_ids=False`): the loop dropped them",
    "  from every batch anyway (`auto_register_policy_transforms=False` was already set: a",
    "  feed-forward actor needs no `InitTracker`);",
    "- the collector runs the actor as `SamplingPolicy`: the same random actions from the same",
    "  RNG draws, without building a `TanhNormal` per step or scoring the sample, and without",
    "  `loc`, `scale` and `action_log_prob` in the stored batches (no loss reads them; a run",
    "  resumed from a buffer that holds them keeps the actor, `collection_policy`);",
    "- the replay batches of 64 updates drawn by one `sample()` and split",
    "  (`replay_buffer.batches_per_call=64`, `sample_batches`): one gather over the stored",
    "  entries instead of one per update. Each batch is distributed as before, but every",
    "  index is drawn before the updates' action noise instead of in between, so a seed",
    "  learns another sequence of batches: not pinned (the pinned test runs with `=1`); its",
    "  learning per frame is measured instead (`learning.md`, the fast-loop rows).",
    "",
    "Not changed, on purpose:",
    "",
    "- Adam stays the loop over parameters: `foreach=True` gives the same arithmetic (the",
    "  pinned test passes with it) but no gain at these sizes (its row above); the runs of",
    "  this page and of throughput.md's loop section were measured with it on, before it was",
    "  taken out again.",
    "- Host syncs: the update loop already read the losses once per collector batch",
    "  (`.item()` on the batch mean of the stacked loss tensordicts, 200 updates at the default",
    "  batch and UTD 1); the loop's one sync left per update is the guard's verdict, which",
    "  must come before `optimizer.step()` (the losses may make their own). On this CPU-only",
    "  machine a sync waits for no device anyway.",
    "- Replay sampling keeps `TensorDictReplayBuffer.sample()` and its `RandomSampler`; its",
    "  prefetch samples in a thread, drawing from the global RNG while the update draws from",
    "  it too: the order of the draws, and so what a seed learns, would change from run to run.",
    "- The update itself, as profiled here: TorchRL's `SACLoss` (and our `SFSACLoss`) vmaps",
    "  the twin critics, so each critic layer is an `aten::bmm` plus a separate bias add",
    "  instead of one `aten::addmm` per twin, and the loss spends milliseconds per update in",
    "  Python outside operators (the tensordict and functional-parameter bookkeeping, see",
    "  the update rows above). Changed since: the twins run as one batched matmul per layer",
    "  on the stacked parameters (`acsf_torchrl.modules.twins.stacked_forward`, the recipe's",
    "  default `loss.deactivate_vmap=false`, for both losses: `BatchedSACLoss` is `SACLoss`",
    "  with it), which keeps vmap's numbers without its per-call parameter swapping; the loop",
    "  over the twins (`loss.deactivate_vmap=true`, the default before) computes the same",
    "  losses with gradients that differ in the last bits. Their frames/s: the loop section of",
    "  [throughput.md](throughput.md); `tests/recipes/test_learning_pinned.py` checks that the",
    "  defaults learn what vmap learned, update by update, on a tiny run. `SFSACLoss` also runs",
    "  its actor and frozen task weights as a copy bound to the loss's parameters",
    "  (`BoundModule`, the ACSF row above) instead of swapping them in at every call: the",
    "  same numbers, a little less Python per update; and it draws and scores the actor's",
    "  action from the head's `loc` and `scale` directly (`actor_rsample_log_prob`, the",
    "  `actor sampled` row): TorchRL's `TanhNormal` arithmetic, op for op (same numbers,",
    "  gradients and RNG draws, pinned), without building the distribution and its transforms",
    "  twice per update. SAC's loss stays TorchRL's `SACLoss` code: its `actor_loss` and",
    "  `_compute_target_v2` ask the actor for its distribution, which `make_actor` makes a",
    "  `LazyTanhNormal` on the (-1, 1) box (the `SAC update` row): a `TanhNormal` whose",
    "  `rsample_and_log_prob` (all `SACLoss` asks of it) is the same arithmetic without",
    "  building it; anything else builds it (pinned: same numbers, gradients and RNG draws).",
    "- Batched envs (`env.num_envs`) were already the recipe's fast path; their frames/s are",
    "  in [throughput.md](throughput.md), their learning per frame is planned",
    "  (`benchmarks/learning_plan.py`, the last runs).",
]


def write_page(res: dict, out: Path) -> None:
    args = argparse.Namespace(**res["args"])
    runs = {name: [LoopTimes(**t) for t in ts] for name, ts in res["runs"].items()}
    names = list(runs)
    base = "plain PyTorch SAC"

    def med(name: str, fn: Callable[[LoopTimes], float]) -> float:
        return statistics.median(fn(t) for t in runs[name])

    lines = [
        "# Profile of one training iteration (issue 17)",
        "",
        "Written by `benchmarks/profile_loop.py` (`python benchmarks/profile_loop.py`).",
        "",
        "## Machine and setup",
        "",
        *res["machine"],
        f"- measured {res['at']} in {res['wall_s'] / 60:.1f} min, load average at its start "
        f"{', '.join(f'{x:.1f}' for x in res['load'])}. {args.note}".rstrip(),
        *(
            [
                f"- the changes one by one re-measured {m['at']}, load average at its start "
                f"{', '.join(f'{x:.1f}' for x in m['load'])}. {m['note']}".rstrip()
            ]
            if (m := res.get("changes_measured"))
            else []
        ),
        "",
        "Goal-conditioned SAC at equal sizes: actor and twin critics hidden 256x256 (ReLU), batch",
        "256, UTD 1 (one update per frame), Adam 3e-4, no layer norm in the critic (CleanRL has",
        "none), the multi-goal reacher (frame_skip 2, 100-step episodes). `recipe SAC` /",
        "`recipe ACSF` = `recipes/multigoal_reacher.py`'s loop (`acsf_torchrl.training.loop.train`)",
        f"with `{' '.join(EQUAL_SIZES)}`; `plain PyTorch SAC` = `plain_loop` in `benchmarks/throughput_loops.py`",
        "(CleanRL's loop: numpy env, tensor buffer, three Adams, losses read every 100 updates).",
        f"Each run: {args.random_frames} random frames, then {args.frames} frames with updates;",
        f"{args.rounds} interleaved rounds (cells: median over rounds).",
        "Per phase: wall milliseconds per frame of the learning stage, from the loops' own",
        "timers (`LoopTimes`); evaluation and checkpoints left out.",
        "",
        "| phase | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for phase in LOOP_PHASES:
        cells = [f"{med(n, lambda t, p=phase: ms_per_frame(t, p)):.2f}" for n in names]
        lines.append(f"| {phase} | " + " | ".join(cells) + " |")
    totals = [med(n, lambda t: 1000 / t.frames_per_s(learning=True)) for n in names]
    lines.append("| **total** | " + " | ".join(f"**{t:.2f}**" for t in totals) + " |")
    fps = [med(n, lambda t: t.frames_per_s(learning=True)) for n in names]
    lines.append("| frames/s | " + " | ".join(f"{f:.1f}" for f in fps) + " |")
    ref = fps[names.index(base)]
    lines.append("| vs plain | " + " | ".join(f"{f / ref:.2f}x" for f in fps) + " |")
    lines += ["", *reading(runs, base)]
    lines += [
        "",
        "## Inside each phase (torch.profiler)",
        "",
        f"One more run of each ({args.profile_frames} learning frames) under `torch.profiler`",
        "(which slows every operator down a little, alike for both loops): per phase, its wall",
        "ms per learning frame in that run, how much of it operators took (self CPU time, all",
        "operators), the rest (Python between operators: module calls, TensorDict and",
        "vmap bookkeeping, the env's Python), and the operators that took the most.",
        "",
    ]
    for name, phases in res["operators"].items():
        lines += [f"### {name}", ""]
        for phase in LOOP_PHASES:
            ops = dict(phases.get(phase, {}))
            wall = ops.pop("(wall)", float("nan"))
            ranked = sorted(ops.items(), key=lambda kv: -kv[1])
            total = sum(ops.values())
            top = ", ".join(f"`{k}` {v:.2f}" for k, v in ranked[:6])
            lines.append(
                f"- {phase}: {wall:.2f} ms wall, {total:.2f} in operators, "
                f"{wall - total:.2f} outside them; {top}"
            )
        lines.append("")
    lines += [
        "## The changes one by one",
        "",
        "Each change of the speed work against what it replaced, interleaved in one process",
        "(calls per second, medians of 7 repeats; `profile_changes.changes_one_by_one`), on the",
        "recipe's SAC at the sizes above (the ACSF row: its ACSF, eq. 8's constant feature",
        "dropped); the saving is per call, an update or a collector batch:",
        "",
        "| what | before, ms per call | after, ms per call | saved per call, ms |",
        "|---|---|---|---|",
    ]
    for group, rates in res["changes"].items():
        (_, before), (_, after) = rates.items()
        lines.append(
            f"| {group}: {' vs '.join(n.split(': ', 1)[1] for n in rates)} | "
            f"{1000 / before:.3f} | {1000 / after:.3f} | {1000 / before - 1000 / after:.3f} |"
        )
    lines.append("")
    lines += [*SPEED_WORK, ""]
    if "before_after" in res:
        lines += [
            "## Before and after the speed work",
            "",
            f"`--before {args.before_label}`: the recipe script of that commit and of this",
            "checkout, each run as a user runs it (a subprocess) at the sizes above, timed from",
            "a timestamp at each collector batch's log call (the one the loop makes per batch,",
            "in both versions): ms from the first batch with updates to the last, per frame",
            f"between; interleaved, {args.rounds} rounds (medians).",
            "",
            "| agent | before, ms per frame | after, ms per frame | after / before (time) |",
            "|---|---|---|---|",
        ]
        for agent, by in res["before_after"].items():
            b, a = (statistics.median(by[k]) for k in ("before", "after"))
            cells = [
                f"{statistics.median(by[k]):.2f} [{min(by[k]):.2f}–{max(by[k]):.2f}]"
                for k in ("before", "after")
            ]
            lines.append(f"| {agent} | {cells[0]} | {cells[1]} | {a / b:.2f} |")
        lines += [
            "",
            "Cells: median [min–max] over rounds. The rounds of one checkout spread wider than",
            "what the changes above save per frame (the guard's saving per update is a few",
            "percent of a frame): on this shared machine the end-to-end comparison cannot resolve",
            "it, the one-by-one table above can.",
            "",
        ]
    out.write_text("\n".join(lines).rstrip() + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=1000, help="frames with updates per run")
    parser.add_argument("--random-frames", type=int, default=1000, help="random frames first")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--profile-frames", type=int, default=200)
    parser.add_argument(
        "--before",
        type=Path,
        default=None,
        help="a checkout of the code before (e.g. git worktree add /tmp/before <commit>):"
        " its recipe script timed against this one's",
    )
    parser.add_argument("--before-label", default="", help="how the page names --before")
    parser.add_argument("--note", default="", help="what else ran meanwhile")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "profile.md")
    parser.add_argument(
        "--report-only", action="store_true", help="rewrite the page from the last run's JSON"
    )
    parser.add_argument(
        "--changes-only",
        action="store_true",
        help="re-measure only the changes one by one (a few minutes), the rest kept from the JSON",
    )
    args = parser.parse_args()
    if args.report_only:
        write_page(json.loads(RAW.read_text()), args.out)
        print(f"wrote {args.out} from {RAW}")
        return
    torch.set_num_threads(1)
    if args.changes_only:
        res = json.loads(RAW.read_text())
        at = {"at": time.strftime("%Y-%m-%d %H:%M"), "load": os.getloadavg(), "note": args.note}
        res["changes"], res["changes_measured"] = changes_one_by_one(repeats=7), at
        RAW.write_text(json.dumps(res, indent=1))
        write_page(res, args.out)
        print(f"wrote {args.out} (the changes one by one)")
        return
    load, t0 = os.getloadavg(), time.perf_counter()
    res: dict = {"machine": machine(), "at": time.strftime("%Y-%m-%d %H:%M"), "load": load}
    res["args"] = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    runs = interleaved_runs(candidates(args.frames, args.random_frames), args.rounds)
    res["runs"] = {name: [dataclasses.asdict(t) for t in ts] for name, ts in runs.items()}
    res["operators"] = {
        name: operator_profile(fn)
        for name, fn in candidates(args.profile_frames, args.random_frames).items()
        if args.profile_frames > 0  # 0: no profiler pass
    }
    res["changes"] = changes_one_by_one(repeats=7)
    if args.before is not None:
        res["before_after"] = before_after(args.before, args)
    res["wall_s"] = time.perf_counter() - t0
    RAW.parent.mkdir(parents=True, exist_ok=True)
    RAW.write_text(json.dumps(res, indent=1))
    write_page(res, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
