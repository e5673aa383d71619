"""Figures of the insertion's observable effect (svip.skills.effects) against the simulator.

  python scripts/effect_figures.py demos data/demos [--effects DIR]
  python scripts/effect_figures.py rollouts --trials 10 [--seed 1000] [--noise]

`demos`: per recorded demonstration, its perceived observations through a scene graph builder
(as the monitor sees them), the effect checked on every observation with fresh perception: the
first frame it holds and the first the watch reports vs the first step with reward 4 (from
the bag), and whether it holds at the end. `rollouts`: the learned policy from G_pre (the
scripted insertion up to the demonstrations' T_pre start), perceived every camera frame, the
effect watched on the PlanningScene and on the graph; the simulator's reward is read here, by
this harness only, to score it: false positives (observed while the reward is below 4), misses
(reward 4 and never observed), latency in control steps. Seeds below 100000 only.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from svip.cell.objects import object_registry
from svip.files import write_json_atomic
from svip.skills.effects import EffectWatch, load_effect_settings, load_effects, relative_frame
from svip.skills.registry import find_skills

HELD_OUT = 100000  # seeds from here are for the final report
# the labels of the objects whose masks are probed (declared in config/objects.yaml)
OBJECT_LABELS = tuple(object_registry().label_of(name) for name in ("peg", "socket"))


def probed_frame(frame, rng, mask_px: int, T_offset):
    """A probe of the realistic perception another branch adds (not that profile): each object's
    mask eroded or dilated by 1..mask_px px at random (a dilation bleeds onto the gripper or
    the table, never onto the other object), and the camera pose off by T_offset (fixed per
    trial)."""
    import dataclasses

    from scipy import ndimage

    labels = frame.labels.copy()
    for label in OBJECT_LABELS if mask_px else ():
        mask = frame.labels == label
        px = int(rng.integers(1, mask_px + 1))
        if rng.random() < 0.5:
            labels[mask & ~ndimage.binary_erosion(mask, iterations=px)] = 1  # table
        else:
            grown = ndimage.binary_dilation(mask, iterations=px) & ~mask
            labels[grown & ~np.isin(frame.labels, OBJECT_LABELS)] = label
    return dataclasses.replace(frame, labels=labels, T_world_cam=frame.T_world_cam @ T_offset)


def camera_offset(rng, mm: float, deg: float) -> np.ndarray:
    """A rigid offset of `mm` millimetres and `deg` degrees about random axes."""
    from scipy.spatial.transform import Rotation

    axis = rng.normal(size=3)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(np.radians(deg) * axis / np.linalg.norm(axis)).as_matrix()
    direction = rng.normal(size=3)
    T[:3, 3] = mm / 1000.0 * direction / np.linalg.norm(direction)
    return T


def demos(args: argparse.Namespace) -> int:
    from svip.bags import read_episode
    from svip.commands.segment import expand
    from svip.scene_graph.builder import SceneGraphBuilder
    from svip.scene_graph.episodes import observations_from_episode

    effect = load_effects([args.effects])[args.skill]
    frames = load_effect_settings().watch_frames
    rows = []
    for bag in expand(args.bags):
        episode = read_episode(bag)
        observations = observations_from_episode(episode)
        builder, watch = SceneGraphBuilder(), EffectWatch(effect, frames)
        first_hold = first_watch = None
        last_fresh = None
        for k, obs in enumerate(observations):
            graph = builder.update(obs)
            if not all(obs.object_centres.get(o) is not None for o in effect.objects):
                continue
            observed = watch.update(graph)
            last_fresh = watch.streak > 0
            if watch.streak > 0 and first_hold is None:
                first_hold = k
            if observed and first_watch is None:
                first_watch = k
        reward = episode.reward
        k4 = int(np.argmax(reward >= 4)) if np.any(reward >= 4) else None
        rows.append((bag.name, k4, first_hold, first_watch, last_fresh, watch.observed))
        print(
            f"{bag.name}: reward 4 at step {k4}; effect first holds at {first_hold}, watch "
            f"({frames} frames) at {first_watch}; holds at the end: {last_fresh}, "
            f"observed at the end: {watch.observed}"
        )
    ends = sum(r[5] for r in rows)
    early = [r for r in rows if r[2] is not None and (r[1] is None or r[2] < r[1])]
    early_watch = [r for r in rows if r[3] is not None and (r[1] is None or r[3] < r[1])]
    lead = [r[1] - r[2] for r in early]
    lag = [r[3] - r[1] for r in rows if r[3] is not None and r[1] is not None]
    print(
        f"{len(rows)} demonstrations: observed at the end in {ends}; first single-frame hold "
        f"before reward 4 in {len(early)} (by {min(lead, default=0)}..{max(lead, default=0)} "
        f"steps), watch before reward 4 in {len(early_watch)}; watch - reward-4 step: "
        f"min {min(lag, default=None)}, mean {np.mean(lag) if lag else None:.1f}, "
        f"max {max(lag, default=None)}"
    )
    return 0


def rollouts(args: argparse.Namespace) -> int:
    from svip.cell.bridge import CellBridge
    from svip.commands.eval_skill import reach_g_pre
    from svip.config import load_yaml
    from svip.execution.cell import InProcessCell
    from svip.learning.fitting import use_configured_threads
    from svip.learning.skill_models import LearnedSkillModels
    from svip.perception.clouds import perceive
    from svip.perception.noise import noisy_frame
    from svip.planning.scene import PlanningScene
    from svip.scene_graph.builder import SceneGraphBuilder

    if args.seed + args.trials > HELD_OUT:
        print(f"seeds from {HELD_OUT} are held out", file=sys.stderr)
        return 2
    use_configured_threads()
    effect = load_effects([args.effects])[args.skill]
    frames = load_effect_settings().watch_frames
    train = load_yaml("train.yaml")
    models = LearnedSkillModels.load(find_skills().get(args.skill).trained_models_dir())
    runner = models.policy(args.skill)
    bridge = CellBridge(setup=args.setup, seed=args.seed, on_limit=str(train["eval"]["on_limit"]))
    dt = bridge.cell.cfg.control_dt
    limit = round(args.timeout / dt)
    records = []
    for seed in range(args.seed, args.seed + args.trials):
        began = time.perf_counter()
        bridge.reset(args.setup, seed)
        reach_g_pre(bridge, args.start_step)
        cell = InProcessCell(bridge, noise=args.noise, seed=seed)
        rng = np.random.default_rng(seed)
        mm, deg = args.camera_offset
        T_offset = camera_offset(rng, mm, deg)
        runner.reset(seed)
        watches = {"scene": EffectWatch(effect, frames), "graph": EffectWatch(effect, frames)}
        builder = SceneGraphBuilder()
        first = {"reward4": None, "scene": None, "graph": None}
        false_frames = {"scene": 0, "graph": 0}
        camera_frames, clouds, stop = 0, [], limit
        alongs: dict[str, list[float]] = {"before": [], "after": []}
        for k in range(limit):
            if k % cell.camera_period_steps == 0:
                frame = bridge.capture()
                if args.noise:
                    frame = noisy_frame(frame, bridge.perception.noise, rng)
                frame = probed_frame(frame, rng, args.mask_px, T_offset)
                seen = perceive(frame, bridge.perception)
                scene = PlanningScene.from_perception(seen, bridge.joint_positions())
                # the policy keeps an object's last cloud over a frame that misses it
                clouds = [
                    seen.object_clouds[o] if len(seen.object_clouds.get(o, ())) else last
                    for o, last in zip(
                        runner.objects,
                        clouds or [np.zeros((0, 3))] * len(runner.objects),
                        strict=True,
                    )
                ]
                graph = builder.update(scene.observation(time=k * dt))
                reward = bridge.cell.reward()  # the referee's, for scoring only
                if all(n in scene.objects for n in effect.objects):
                    child, parent = (scene.objects[n] for n in effect.objects)
                    along = relative_frame(child.centre, child.yaw, parent.centre, parent.yaw)[0]
                    key = "after" if first["reward4"] is not None else "before"
                    alongs[key].append(float(along))
                camera_frames += 1
                for name, source in (("scene", scene), ("graph", graph)):
                    observed = watches[name].update(source)
                    if args.verbose:
                        print(f"  step {k} reward {reward:.0f} {name}: {watches[name].why}")
                    if observed:
                        first[name] = k if first[name] is None else first[name]
                        # the reward flickers below 4 with the peg in (contacts come and
                        # go): a false frame is one before the reward ever reached 4
                        false_frames[name] += int(first["reward4"] is None)
                if all(first[n] is not None for n in watches) and stop == limit:
                    stop = min(limit, k + args.after_steps)
            if k >= stop:
                break
            bridge.submit_action(runner.step(bridge.joint_positions(), clouds))
            bridge.step()
            if first["reward4"] is None and bridge.cell.reward() >= 4:
                first["reward4"] = k + 1
        record = {
            "seed": seed,
            "reward4_step": first["reward4"],
            "max_reward": int(bridge.cell.max_reward),
            "camera_frames": camera_frames,
            # the peg's perceived depth in the socket: the smallest before reward 4 (how close
            # a not-yet-done insertion came to the bound), the largest after it
            "along_min_before_m": round(min(alongs["before"], default=np.nan), 4),
            "along_max_after_m": round(max(alongs["after"], default=np.nan), 4),
            "wall_s": round(time.perf_counter() - began, 1),
        }
        for name in watches:
            record[f"{name}_observed_step"] = first[name]
            record[f"{name}_false_frames"] = false_frames[name]
            before = first[name] is not None and (
                first["reward4"] is None or first[name] < first["reward4"]
            )
            record[f"{name}_before_reward4"] = bool(before)
            record[f"{name}_latency_steps"] = (
                first[name] - first["reward4"]
                if first[name] is not None and first["reward4"] is not None
                else None
            )
        records.append(record)
        print(json.dumps(record), flush=True)
    reached = [r for r in records if r["reward4_step"] is not None]
    noise = "on" if args.noise else "off"
    mm, deg = args.camera_offset
    probe = f"masks +-1..{args.mask_px} px, camera off {mm} mm {deg} deg"
    print(f"{len(records)} rollouts (depth noise {noise}; {probe}), {len(reached)} reach reward 4")
    upper = effect.expected[0] + effect.above[0]
    before = [r["along_min_before_m"] for r in records]
    after = [r["along_max_after_m"] for r in records]
    print(
        f"  along bound {upper:.4f} m: smallest before reward 4 {np.nanmin(before):.4f}, "
        f"largest after {np.nanmax(after):.4f}"
    )
    for name in ("scene", "graph"):
        misses = sum(1 for r in reached if r[f"{name}_observed_step"] is None)
        fp = sum(1 for r in records if r[f"{name}_before_reward4"])
        fp_frames = sum(r[f"{name}_false_frames"] for r in records)
        lat = [
            r[f"{name}_latency_steps"] for r in reached if r[f"{name}_latency_steps"] is not None
        ]
        print(
            f"  {name}: false positives (observed before reward 4) {fp}/{len(records)}, "
            f"observed frames before reward 4: {fp_frames}; misses {misses}/{len(reached)}; "
            f"latency steps min {min(lat, default=None)} mean "
            f"{(np.mean(lat) if lat else float('nan')):.1f} max {max(lat, default=None)}"
        )
    if args.json:
        write_json_atomic(Path(args.json), records)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--skill", default="insert", help="the skill (its folder's effect.json)")
    sub = parser.add_subparsers(dest="what", required=True)
    d = sub.add_parser("demos")
    d.add_argument("bags", nargs="+")
    r = sub.add_parser("rollouts")
    r.add_argument("--trials", type=int, default=10)
    r.add_argument("--seed", type=int, default=1000)
    r.add_argument("--setup", default="id")
    r.add_argument("--start-step", type=int, default=139, help="the demos' mean T_pre start")
    r.add_argument("--timeout", type=float, default=8.0, help="policy seconds per trial")
    r.add_argument("--after-steps", type=int, default=25, help="steps run on after both watches")
    r.add_argument("--noise", action="store_true", help="depth noise model on")
    r.add_argument("--mask-px", type=int, default=0, help="probe: masks off by 1..N px")
    r.add_argument(
        "--camera-offset", type=float, nargs=2, default=(0.0, 0.0), metavar=("MM", "DEG"),
        help="probe: the camera pose off by MM millimetres and DEG degrees",
    )  # fmt: skip
    r.add_argument("--json", default=None)
    r.add_argument("--verbose", action="store_true", help="every camera frame's verdict")
    args = parser.parse_args()
    args.effects = find_skills().get(args.skill).path
    return demos(args) if args.what == "demos" else rollouts(args)


if __name__ == "__main__":
    raise SystemExit(main())
