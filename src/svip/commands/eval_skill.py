"""`svip eval --skill NAME`: the learned bimanual policy's success from in-distribution G_pre
states. Each trial resets the cell of the skill's task (skill.yaml `task`: the insertion for
`insert`, the transfer cube for `handoff`) to (setup, seed), runs the task's scripted
demonstration up to the demonstrations' mean T_pre start (the skill's objects grasped as its
demonstrations held them), then streams the policy through the in-process cell (clouds from
perception at 10 Hz) until the skill's effect is seen or the timeout. The referee's verdict
(the task's success rule: reward 4 reached; the handoff's also asks that the right gripper has
let go) is the trial's success; `effect_seen` says whether the robot saw it done, so the two
can be compared."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from svip.cell.setups import check_setup_name
from svip.cell.tasks import task_registry
from svip.config import load_yaml
from svip.evaluation.workers import add_worker_arguments
from svip.files import write_json_atomic
from svip.learning.training import progress_enabled
from svip.perception.profiles import PROFILE_NAMES
from svip.planning.ablation import ABLATIONS
from svip.planning.assembly import SWITCHING
from svip.skills.registry import find_skills

AGENTS = ("svip", "dp", "act")  # svip.baselines.BASELINES after SViP


def add_arguments(parser: argparse.ArgumentParser) -> None:
    cfg = load_yaml("train.yaml")
    ev = cfg["eval"]
    skills = find_skills().names
    parser.description = (
        "Evaluate a learned skill: with --skill NAME (a skill folder's), the policy's success "
        "rate from in-distribution G_pre states (the scripted demonstration up to the bimanual "
        "segment's start) over seeded trials."
    )
    parser.add_argument("--skill", choices=skills, default=None, help="evaluate this skill")
    tasks = task_registry()
    parser.add_argument(
        "--task", choices=tasks.names, default=None,
        help=f"with --setup: the cell task SViP runs (tasks.yaml; default {tasks.default.name}): "
        "its MJCF, objects and setups; the planner plans with the task's skill and the goal is "
        "(DoneBiOp <skill>) unless --goal says otherwise",
    )  # fmt: skip
    parser.add_argument("--trials", type=int, default=50, help="seeded trials (50)")
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="first seed; seeds count up (default: 1000 with --skill, 0 with --setup; reported "
        "figures use held-out seeds from 100000, docs/evaluation.md)",
    )
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    parser.add_argument(
        "--models", default=None,
        help=f"svip train folder (the skill folder's models/: config/skills/{cfg['skill']}/models; "
        "without --skill: the models of a planner of one skill, default each skill folder's)",
    )  # fmt: skip
    parser.add_argument(
        "--skills", default=None,
        help=f"skill dataset, for T_pre (the skill's in train.yaml's skill_data, else "
        f"{cfg['dataset']})",
    )  # fmt: skip
    parser.add_argument(
        "--setup",
        default=None,
        help="without --skill: run SViP on this setup of the task (insertion: id, xy-ood, "
        "xyh-ood, unreachable, unsafe; handoff: id, ood; combined: multiple-instructions, each "
        "bringing its goal); with --skill: the cell setup of the "
        f"G_pre states ({ev['setup']})",
    )
    parser.add_argument(
        "--agent", choices=AGENTS, default="svip",
        help="with --setup: who runs the trials: SViP (default), or an end-to-end baseline "
        "trained with `svip train --baseline dp|act` (dp: Diffusion Policy, act: ACT), run "
        "closed-loop from the setup's start for the whole episode, on the same seeds",
    )  # fmt: skip
    parser.add_argument(
        "--baselines", default=None,
        help="with --agent dp|act: the folder of the baselines' <name>/ folders "
        "(baselines.yaml's out)",
    )  # fmt: skip
    parser.add_argument(
        "--episode-limit", type=float, default=None, metavar="SECONDS",
        help="with --setup: the episode limit in simulated seconds over every executed control "
        "step, for every agent alike (evaluation.yaml's referee.episode_limit_s; shorter only "
        "for smoke runs)",
    )  # fmt: skip
    parser.add_argument(
        "--switching",
        choices=SWITCHING,
        default="learned",
        help="SViP: switching conditions from the learned generators, or sampled from the "
        "demonstrations (the non-learned baseline)",
    )
    parser.add_argument(
        "--ablate", action="append", default=[], choices=ABLATIONS, metavar="PART",
        help="SViP in process: take a learned part out (validator: SafeBiOp always holds, "
        "nothing is moved out of a skill's way); repeatable",
    )  # fmt: skip
    parser.add_argument("--md", default=None, help="SViP: markdown table (default beside --json)")
    parser.add_argument(
        "--perception", choices=PROFILE_NAMES, default="realistic",
        help="with --setup: what the camera and segmenter deliver (perception.yaml's "
        "profiles): ideal renders, or realistic (depth noise, segmentation errors, a camera "
        "calibration error per trial, frame latency; the default)",
    )  # fmt: skip
    parser.add_argument("--verbose", action="store_true", help="SViP: print every step")
    parser.add_argument(
        "--ros", action="store_true",
        help="SViP: through the whole node graph (launched once; reset_cell and execute_plan "
        "per trial) instead of in process",
    )  # fmt: skip
    parser.add_argument(
        "--resubmits", type=int, default=1, metavar="N",
        help="with --ros: a trial's execute_plan goal is sent again up to N times to the "
        "planner restarted after its death, which plans from the scene as it sees it then "
        "(default 1; 0: the trial fails, naming the planner's death)",
    )  # fmt: skip
    parser.add_argument(
        "--resources", type=int, default=None, metavar="EVERY",
        help="with --ros: sample each node process's resident memory (RSS), threads and open "
        "files at the start, every EVERY trials and at the end, and after the graph's "
        "shutdown list any node process left alive and any Fast DDS shared-memory file the "
        "nodes left in /dev/shm; printed at the end and written to --json's 'resources' "
        "(samples kept beside F as they are taken: an interrupted run resumes them too)",
    )  # fmt: skip
    parser.add_argument(
        "--timeout", type=float, default=float(ev["timeout_s"]),
        help=f"policy time limit per trial, seconds ({ev['timeout_s']})",
    )  # fmt: skip
    parser.add_argument(
        "--goal", default=None,
        help="SViP: goal formula, e.g. '(and (On pole pad) (DoneBiOp insert))' "
        "(default: planner.yaml's)",
    )  # fmt: skip
    parser.add_argument(
        "--region", action="append", default=[], metavar="NAME:X,Y,HALF_X,HALF_Y",
        help="SViP: a named region on the table (metres) that goals may use; repeatable",
    )  # fmt: skip
    add_worker_arguments(parser, "with --setup: the trials")
    parser.add_argument(
        "--start-step", type=int, default=None,
        help="scripted steps before the policy (default: the dataset's mean T_pre start)",
    )  # fmt: skip


def segment_start(skills: str | Path, skill: str) -> int:
    from svip.learning.skill_data import mean_segment_start, skill_samples
    from svip.scene_graph.dataset import SkillDataset

    return mean_segment_start(skill_samples(SkillDataset.read(skills), skill))


def reach_g_pre(bridge: Any, steps: int, watch: Any = None, period: int = 5) -> None:
    """Run the scripted demonstration of the bridge's cell task (the insertion, the handoff)
    for `steps` control steps from the reset state; `watch` (a callable) is called every
    `period` steps and after the last one (the camera's rate while the robot keeps its held
    account)."""
    from svip.demos.scripts import task_script

    actions = task_script(bridge.cell.task).actions(bridge.setup, bridge.cell.start_command)
    if not 0 <= steps < len(actions):
        raise ValueError(f"start step {steps} outside the script's 0..{len(actions) - 1}")
    for k, action in enumerate(actions[:steps]):
        if watch is not None and k % period == 0:
            watch()
        bridge.submit_action(action)
        bridge.step()
    if watch is not None:
        watch()


def run_trial(
    bridge: Any,
    runner: Any,
    seed: int,
    setup: str,
    start: int,
    timeout: float,
    effect: Any,
    profile: Any = None,
):
    from svip.evaluation.referee import Referee
    from svip.execution.cell import InProcessCell
    from svip.execution.held import WatchedAccount
    from svip.skills.effects import load_effect_settings

    bridge.reset(setup, seed)
    cell = InProcessCell(bridge, seed=seed, profile=profile)
    # the robot's held account of the grasps the script made, kept from what it perceives
    account = WatchedAccount(load_effect_settings().held_account)
    reach_g_pre(bridge, start, lambda: account(cell.observe()[0]), cell.camera_period_steps)
    g_pre_reward = bridge.cell.reward()
    referee = Referee(bridge.cell)
    began = time.perf_counter()
    try:
        seen = cell.run_policy(runner, runner.objects, timeout, seed, effect, account)
        success = referee.done(effect.skill)
    finally:
        referee.close()
    return {
        "seed": seed,
        "success": bool(success),
        "effect_seen": bool(seen),
        "g_pre_reward": int(g_pre_reward),
        "max_reward": int(bridge.cell.max_reward),
        "policy_steps": cell.policy_steps,
        "policy_time_s": round(cell.policy_steps * bridge.cell.cfg.control_dt, 3),
        "chunks": int(runner.chunks),
        "wall_s": round(time.perf_counter() - began, 2),
    }


def evaluate(args: argparse.Namespace) -> dict[str, Any]:
    from svip.cell.bridge import CellBridge
    from svip.learning.fitting import use_configured_threads
    from svip.learning.skill_models import LearnedSkillModels

    if args.trials < 1:
        raise ValueError(f"--trials must be >= 1, got {args.trials}")
    use_configured_threads()
    from svip.commands.train import skill_data_paths

    folder = find_skills().get(args.skill)
    skill = folder.name
    dataset = args.skills or skill_data_paths(skill)[1]
    models = LearnedSkillModels.load(args.models or folder.trained_models_dir(), skill)
    start = args.start_step if args.start_step is not None else segment_start(dataset, skill)
    runner = models.policy(skill)
    from svip.skills.effects import load_effects

    effect = load_effects([folder.path])[skill]
    on_limit = str(load_yaml("train.yaml")["eval"]["on_limit"])
    # the cell of the skill's task (its MJCF, objects, setups and success rule)
    bridge = CellBridge(setup=args.setup, seed=args.seed, on_limit=on_limit, task=folder.task)
    seeds = range(args.seed, args.seed + args.trials)
    from svip.perception.settings import load_perception_config

    profile = load_perception_config().profile(args.perception)
    records = []
    bar = tqdm(seeds, desc=f"eval {args.skill}", disable=not progress_enabled())
    for seed in bar:
        records.append(
            run_trial(bridge, runner, seed, args.setup, start, args.timeout, effect, profile)
        )
        bar.set_postfix(success=f"{sum(r['success'] for r in records)}/{len(records)}")
    succeeded = [r for r in records if r["success"]]
    return {
        "skill": args.skill,
        "task": folder.task,
        "setup": args.setup,
        "perception": args.perception,
        "trials": len(records),
        "successes": len(succeeded),
        "success_rate": len(succeeded) / len(records),
        "start_step": start,
        "timeout_s": args.timeout,
        "objects": list(runner.objects),
        "policy_head": models.policy_model.config.head,
        "mean_success_time_s": float(np.mean([r["policy_time_s"] for r in succeeded]))
        if succeeded
        else None,
        "models_manifest": {k: models.manifest.get(k) for k in ("command", "data_hash", "seed")},
        "records": records,
    }


def run(args: argparse.Namespace) -> int:
    if getattr(args, "agent", "svip") != "svip" and args.skill is not None:
        print("svip eval: --agent is for --setup runs, not --skill", file=sys.stderr)
        return 2
    if args.task is not None and args.skill is not None:
        print("svip eval: --skill runs in its own task's cell (skill.yaml task); leave --task "
              "out", file=sys.stderr)  # fmt: skip
        return 2
    if args.skill is not None and (args.workers != 1 or args.address is not None):
        print("svip eval: --workers and --address fan out --setup runs, not --skill",
              file=sys.stderr)  # fmt: skip
        return 2
    if args.skill is None:
        if args.setup is None:
            print("svip eval: give --setup NAME (SViP) or --skill NAME", file=sys.stderr)
            return 2
        from svip.commands import eval_svip

        try:
            check_setup_name(args.setup, args.task)
        except ValueError as exc:
            print(f"svip eval: {exc}", file=sys.stderr)
            return 2
        if args.seed is None:
            args.seed = 0
        return eval_svip.run(args)
    if args.setup is None:
        args.setup = load_yaml("train.yaml")["eval"]["setup"]
    if args.seed is None:
        args.seed = 1000
    try:
        result = evaluate(args)
    except ValueError as exc:
        print(f"svip eval: {exc}", file=sys.stderr)
        return 1
    print(
        f"{args.skill}: {result['successes']}/{result['trials']} successes "
        f"({100 * result['success_rate']:.1f}%) from G_pre at step {result['start_step']}, "
        f"setup {result['setup']}, timeout {result['timeout_s']} s"
    )
    if args.json:
        write_json_atomic(Path(args.json), result)
    return 0
