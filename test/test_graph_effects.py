"""Graph test: the scene graph monitor answers (DoneBiOp insert) from perception, the bag
replay as a separate process (svip launch).

A freshly recorded demonstration is replayed into the monitor, which loads the shipped
insertion's effect. (DoneBiOp insert), alone and with Pr(G) literals, is met on the very
observation at which an offline EffectWatch over the same bag first reports the effect (after
the bag's reward reached 4), so the answer comes from the monitor's own perception input;
an unknown skill is a bad request.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import launched
from recorded_demos import record_demos
from test_graph_monitor import (
    MONITOR,
    monitor_clients,
    replay_into_monitor,
    result_of,
    send_goal,
)

from svip.bags import read_episode
from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.episodes import observations_from_episode
from svip.scene_graph.held_account import HeldAccount
from svip.skills.effects import EffectWatch, load_effect_settings, load_effects
from svip.skills.registry import find_skills
from svip_ros import conversions as conv

pytestmark = [pytest.mark.graph, pytest.mark.slow]


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return record_demos(tmp_path_factory.getbasetemp(), 2) / "episode_0000"


def offline_first_observed(bag) -> tuple[float, int, int]:
    """(time, step) at which an EffectWatch over the bag's observations (on the held account,
    as the monitor keeps it) first reports the shipped effect, and the step at which the bag's
    reward first reached 4."""
    effect = load_effects([find_skills().get("insert").path])["insert"]
    settings = load_effect_settings()
    # the monitor's watch: its frames, stillness and shallow limit (scene_graph_monitor)
    watch = EffectWatch.from_settings(effect, settings)
    builder = SceneGraphBuilder()
    account = HeldAccount(settings.held_account, builder.config.grasp.open_off)
    episode = read_episode(bag)
    for k, obs in enumerate(observations_from_episode(episode)):
        graph = builder.update(obs)
        held = account.update(obs, graph)
        fresh = all(obs.object_centres.get(n) is not None for n in effect.objects)
        if fresh and watch.update(graph, held):
            return obs.time, k, int(np.argmax(episode.reward >= 4))
    raise AssertionError("the effect is never observed offline")


def test_the_monitor_answers_done_biop_from_perception(ros_node, tmp_path, bag) -> None:
    at_time, at_step, reward4 = offline_first_observed(bag)
    assert at_step >= reward4
    steps = read_episode(bag).num_steps
    progress, client = monitor_clients(ros_node, tmp_path)
    with launched(MONITOR, tmp_path) as monitor:
        assert client.wait_for_server(timeout_sec=60), "the monitor's action server"
        alone = send_goal(client, "(DoneBiOp insert)", False, 120)
        with_graph = send_goal(client, "(and (AtGrasp right peg) (DoneBiOp insert))", False, 120)
        bad = result_of(send_goal(client, "(DoneBiOp fly)", False, 5.0))
        assert not bad.success and "no effect of skill 'fly' is known" in bad.message
        not_yet = result_of(send_goal(client, "(DoneBiOp insert)", False, 0.0))
        assert not_yet.timed_out and not not_yet.success

        replay_into_monitor(bag, tmp_path / "replay", progress, steps)

        for future in (alone, with_graph):
            done = result_of(future)
            assert done.success and "holds" in done.message, done.message
            graph, _ = conv.from_scene_graph(done.graph)
            assert ("peg", "socket", "Contact") in graph.structure()
            # answered on the observation that completed the watch, as offline
            assert graph.stamp == pytest.approx(at_time, abs=1e-6), (graph.stamp, at_time)
        # the bag ends inserted: still observed, answered at once
        now = result_of(send_goal(client, "(DoneBiOp insert)", False, 0.0))
        assert now.success, now.message
        assert "effect of insert observed" in monitor.output()
        assert "rejected" not in monitor.output()
