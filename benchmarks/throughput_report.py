"""``docs/results/throughput.md`` from the raw numbers of ``throughput.py`` (its JSON): the
tables, the fraction of the matmul peak, the training loop against the plain PyTorch loop,
and the targets of issues 7 and 17 vs what was reached."""

from __future__ import annotations

import os
import platform
import statistics
from pathlib import Path

import torch
from throughput_updates import BATCHED, ENVS, update_flops

from acsf_torchrl.training.loop import LoopTimes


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


def to_sacloss(rates: dict[str, dict[str, float]], name: str) -> float:
    """``name``'s median rate over eager ``SACLoss``'s in the same row."""
    return rates[name]["median"] / rates["SACLoss"]["median"]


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
            + (
                f" Measured on another machine than the other sections: {meta['cpu'][2:]}."
                if meta.get("cpu", res["machine"][0]) != res["machine"][0]
                else ""
            )
        )
    lines += [
        "",
        "## Gradient updates per second (eager)",
        "",
        "Batch 256, Adam, soft target update every update, actor every update, twin critics.",
        "ReLU in every network. `SACLoss` = TorchRL's loss as the recipe uses it; `SFSACLoss` =",
        "ours (`twin_rule=feature_mean`, `entropy_in=separate`, so the critic has `D + 1` outputs;",
        "`w` read from the batch);",
        "`hand-written` = CleanRL-shaped plain PyTorch (three Adams, separate critic and actor",
        "backward passes, as CleanRL its actor backward also fills the critics' gradients, which",
        "are then discarded; `lerp_` target update). Cells: median [min–max] over interleaved repeats",
        f"({res['repeats']} repeats); ratio = median / median of `SACLoss` in the same row. Rows ran",
        "one after the other while the machine's load changed: compare within a row, not across.",
        "",
        "| env | hidden | D | SACLoss | SFSACLoss | hand-written | SFSAC / SAC | hand-written / SAC |",
        "|---|---|---|---|---|---|---|---|",
    ]
    names = ("SACLoss", "SFSACLoss", "hand-written")
    for row in res["updates"]:
        ratios = [f"{to_sacloss(row['rates'], n):.2f}" for n in names[1:]]
        cells = [str(row[k]) for k in ("env", "hidden", "d")]
        cells += [fmt_rate(row["rates"][n]) for n in names] + ratios
        lines.append("| " + " | ".join(cells) + " |")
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
        parts = [
            f"{n} {fmt_rate(r[n])} ({to_sacloss(r, n):.2f}x eager SACLoss)"
            for n in r
            if n != "SACLoss"
        ]
        lines.append(
            head + f"eager SACLoss {fmt_rate(r['SACLoss'])} updates/s; " + "; ".join(parts)
        )
        if "matmul_share" in row:
            lines.append(
                "  share of the update in matmul kernels (torch.profiler self CPU time of "
                "`aten::mm/addmm/bmm`): "
                + ", ".join(f"{n} {v:.0%}" for n, v in row["matmul_share"].items())
            )
        lines.append(
            "  compile warm-up: "
            + ", ".join(f"{n} {s:.0f} s" for n, s in row["compile_s"].items())
            + (f"; failed: {row['errors']}" if row["errors"] else "")
        )
        if "relu_kernel" in row:
            k = row["relu_kernel"]
            us = {n: 1e6 / v["median"] for n, v in k["rates"].items()}
            lines.append(
                f"  one ReLU layer, `relu(x + b)` on {k['shape']} (microseconds per call, medians):"
                f" eager {us['relu']:.0f}, compiled {us['relu compiled']:.0f}; returning also the"
                f" `<= 0` mask a ReLU's backward reads (what the compiled update saves, as bool):"
                f" eager {us['relu + mask']:.0f}, compiled {us['relu + mask compiled']:.0f}"
                f" ({us['relu + mask compiled'] / us['relu + mask']:.1f}x eager)"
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
        names = ("SACLoss", "SACLoss (loop)", "SFSACLoss", "SFSACLoss (loop)")
        for row in res["vmap"]:
            r = row["rates"]
            cells = [f"{fmt_rate(r[n])} ({to_sacloss(r, n):.2f})" for n in names]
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
    if "loop" in res:
        lines += ["", *loop_lines(res["loop"])]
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
    worst = res["updates"][ratios.index(min(ratios))]
    if min(ratios) < 0.95:
        sizes = (*ENVS[worst["env"]], worst["d"], worst["hidden"])
        extra = update_flops(*sizes, sf=True) / update_flops(*sizes, sf=False) - 1
        lines[-1] += (
            f" The slowest, {worst['env']} hidden {worst['hidden']} D {worst['d']}: psi's"
            f" {worst['d'] + 1} outputs (Q's: 1) add {extra:.0%} FLOPs per update"
            f" (`update_flops`), and it takes {1 / min(ratios) - 1:.0%} longer."
        )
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
            line = (
                f"- compiled `SFSACLoss` at least 1.3x eager `SACLoss` at hidden 256: {x:.2f}x "
                f"({'met' if x >= 1.3 else 'not met'})."
            )
            if "SFSACLoss" in r:  # eager SFSACLoss measured in the same child
                own = r["SFSACLoss compiled"]["median"] / r["SFSACLoss"]["median"]
                line += f" Compile gives `SFSACLoss` {own:.2f}x its own eager speed"
                share = c256[0].get("matmul_share", {}).get("SFSACLoss compiled")
                if share is not None:
                    line += f"; matmul kernels, which compile does not speed up, take {share:.0%} of its compiled update"
                relu = c256[0].get("relu_kernel", {}).get("rates", {})
                if relu:
                    slow = relu["relu + mask"]["median"] / relu["relu + mask compiled"]["median"]
                    line += (
                        f"; inductor's fused ReLU kernels that also write the backward's bool"
                        f" mask run {slow:.1f}x slower than eager here (the ReLU row above), and"
                        " every network here is ReLU"
                    )
                breaks = c256[0].get("graph_breaks", {}).get("SFSACLoss", {})
                if not any(b.startswith("Data-dependent") for b in breaks):
                    line += (
                        " (no data-dependent graph break is left in the loss: the breaks listed"
                        " are in the update around it, `zero_grad`, `backward`, `Adam.step`, as"
                        " for `SACLoss`)"
                    )
                line += "."
            lines.append(line)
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


PLAIN = "plain PyTorch SAC"
PLAIN_FUSED = "plain PyTorch SAC, fused Adam"  # the recipe's optim.fused in the plain loop


def loop_lines(loop: dict) -> list[str]:
    """The training-loop table of issue 17 and its targets."""
    runs = {
        name: [LoopTimes(**t) for t in ts] for name, ts in loop["runs"].items()
    }  # one LoopTimes per round

    def med(name: str, **kw) -> float:
        return statistics.median(t.frames_per_s(**kw) for t in runs[name])

    def spread(name: str, **kw) -> str:
        rates = [t.frames_per_s(**kw) for t in runs[name]]
        return f"{statistics.median(rates):.1f} [{min(rates):.1f}–{max(rates):.1f}]"

    base = med(PLAIN, learning=True)
    base_collect = med(PLAIN, learning=True, without=("sample", "update"))
    rounds = len(next(iter(runs.values())))
    lines = [
        "## Training loop: the recipe vs a plain PyTorch loop (issue 17)",
        "",
        "Goal-conditioned SAC at equal sizes: hidden 256x256 (ReLU), batch 256, UTD 1 (one",
        "update per frame), no layer norm in the critic (CleanRL has none), 1 torch thread, the",
        "multi-goal reacher. `recipe ...` = `recipes/multigoal_reacher.py`'s training loop",
        "(`acsf_torchrl.training.loop.train`, in process, `throughput_loops.EQUAL_SIZES`), its",
        "defaults unless a row names an override (the twin critics in one batched matmul per",
        "layer, `loss.deactivate_vmap=false`, `acsf_torchrl.modules.twins.stacked_forward`;",
        "torch's fused Adam, `optim.fused=true`; the replay batches of 64 updates drawn by one",
        "`sample()`, `replay_buffer.batches_per_call=64`, `=1` draws one per update; the",
        "collector runs the actor as `acsf_torchrl.modules.SamplingPolicy`);",
        f"`{PLAIN}` = `throughput_loops.plain_loop`, CleanRL's loop (numpy env, tensor",
        "buffer, three Adams, losses read every 100 updates; `fused Adam`: the same with",
        "`torch.optim.Adam(fused=True)`). Each run: "
        f"{loop['random_frames']} uniformly random frames, then {loop['frames']} frames with",
        f"updates; {rounds} rounds, interleaved (round-robin, rotating order). Frames/s from the",
        "loops' own phase timers (`LoopTimes`), evaluation and checkpoints left out:",
        "*with updates* = collect + extend + sample + update + log of the frames trained on;",
        "*without updates* = the same frames' collect + extend + log alone (the policy acting,",
        "the buffer filled, no sampling or update); *random actions* = the first frames.",
        "`env.num_envs=N` rows step N reacher envs per step call (not learning-per-frame",
        "equal to one env: see `benchmarks/learning_plan.py`'s batched runs). Cells: median",
        "[min–max] over rounds; ratios of medians.",
        "",
        "| loop | frames/s with updates | vs plain | frames/s without updates | vs plain |"
        " frames/s random actions |",
        "|---|---|---|---|---|---|",
    ]
    for name in runs:
        with_updates = med(name, learning=True)
        without = med(name, learning=True, without=("sample", "update"))
        lines.append(
            f"| {name} | {spread(name, learning=True)} | {with_updates / base:.2f}x | "
            f"{spread(name, learning=True, without=('sample', 'update'))} | "
            f"{without / base_collect:.2f}x | {spread(name, learning=False)} |"
        )
    ms = {
        name: {
            p: 1000 * statistics.median(t.learning[p] / t.learning_frames for t in ts)
            for p in ("collect", "extend", "sample", "update", "log")
        }
        for name, ts in runs.items()
    }
    lines += [
        "",
        "Where the milliseconds of a frame with updates go (medians, ms per frame):",
        "",
        "| loop | collect | extend | sample | update | log |",
        "|---|---|---|---|---|---|",
        *(
            f"| {name} | " + " | ".join(f"{v:.2f}" for v in phases.values()) + " |"
            for name, phases in ms.items()
        ),
        "",
        "The per-operator split of each phase is in [profile.md](profile.md).",
        "",
        "Targets of issue 17 (recipe frames/s at UTD 1, 1 thread, equal sizes, vs the plain loop):",
        "",
    ]
    for agent in ("SAC", "ACSF"):
        mine = [n for n in runs if n == f"recipe {agent}" or n.startswith(f"recipe {agent},")]
        ratio = {
            name.removeprefix(f"recipe {agent}"): med(name, learning=True) / base for name in mine
        }
        single = {n: r for n, r in ratio.items() if "num_envs" not in n}
        batched = {n: r for n, r in ratio.items() if "num_envs" in n}
        # judged on the recipe as a user runs it: the overridden rows are context (their
        # ratios move with this machine's noise as much as the default's)
        default = single.get("", float("nan"))
        best = max(batched.values(), default=float("nan"))
        lines.append(
            f"- {agent}: one env "
            + ", ".join(f"{(n.lstrip(', ') or 'the default')} {r:.2f}x" for n, r in single.items())
            + f" ({'met' if default >= 1.0 else 'not met'} by the default: >= 1.0x); batched "
            + ", ".join(f"{n.lstrip(', ')} {r:.2f}x" for n, r in batched.items())
            + f" ({'met' if best >= 1.2 else 'not met'}: goal 1.2x)"
        )
    if PLAIN_FUSED in runs:  # the plain loop given the recipe's fused Adam too
        fused_base = med(PLAIN_FUSED, learning=True)
        lines.append(
            f"- against `{PLAIN_FUSED}` ({fused_base / base:.2f}x the plain loop): "
            + ", ".join(
                f"recipe {agent} {med(f'recipe {agent}', learning=True) / fused_base:.2f}x"
                for agent in ("SAC", "ACSF")
            )
            + " (not a target: the plain loop as CleanRL writes it is the reference)."
        )
    plain_frame = sum(ms[PLAIN].values())
    for agent in ("SAC", "ACSF"):
        update = ms[f"recipe {agent}"]["update"]
        if update >= plain_frame:
            lines.append(
                f"- recipe {agent}'s update phase alone ({update:.2f} ms per frame) takes longer"
                f" than the plain loop's whole frame ({plain_frame:.2f} ms): at UTD 1 no"
                " collection speed-up (batched envs included) reaches 1.0x without a faster"
                " update (the loss; see profile.md)."
            )
    return lines
