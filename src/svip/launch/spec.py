"""The graph file: which nodes to start, with which parameters, and what to do when one dies.

A graph file is YAML:

    graph:
      name: cell                 # shown in logs
      on_node_exit: shutdown     # shutdown | restart | ignore: default policy for a node that dies
      max_restarts: 3            # per node, for the restart policy
      restart_delay_s: 1.0
      shutdown_timeout_s: 10.0   # grace period after SIGINT before SIGTERM, then SIGKILL
      transport: udp             # udp | shared_memory: how the nodes' DDS data goes (below)
    nodes:
      - name: sim_bridge                      # the ROS node name (remapped with __node:=)
        module: svip_sim_bridge.bridge_node   # run as `python -m MODULE`
        params: nodes/sim_bridge.yaml         # ros__parameters file, relative to config/
        parameters: {rate_hz: 50.0}           # overrides, merged over the file's values
        on_exit: restart                      # per-node policy (optional)
        args: []                              # extra command-line arguments (optional)

Parameter files use the ROS form `{node_name or /**: {ros__parameters: {...}}}`.

`transport: udp` (the default) has the nodes send their data over UDP, never Fast DDS's shared
memory: a subscriber killed with SIGKILL left the shared-memory publisher of a large topic
undelivered to every other subscriber for good (Fast DDS 2.14: perception/points stopped for
the planner and the restarted monitor after the monitor's death, in 4 of 5 runs; over UDP in
none). rmw_fastrtps always adds shared memory under the LOCALHOST discovery range, so such a
node discovers its peers by the default (SUBNET) range, on the graph's own ROS domain; clients
under LOCALHOST still find it (its unicast discovery ports are the ones they probe).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from svip.config import ConfigError, config_path, load_yaml

POLICIES = ("shutdown", "restart", "ignore")
TRANSPORTS = ("udp", "shared_memory")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_MODULE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


class LaunchError(ConfigError):
    """A graph file is invalid; the message names the file and the entry."""


@dataclass(frozen=True)
class NodeSpec:
    name: str
    module: str
    parameters: dict[str, Any] = field(default_factory=dict)
    on_exit: str = "shutdown"
    args: tuple[str, ...] = ()


@dataclass(frozen=True)
class GraphSpec:
    name: str
    nodes: tuple[NodeSpec, ...]
    max_restarts: int = 3
    restart_delay_s: float = 1.0
    shutdown_timeout_s: float = 10.0
    transport: str = "udp"
    source: Path | None = None


def node_parameters(params_file: str | Path, node_name: str) -> dict[str, Any]:
    """The ros__parameters for node_name in a ROS parameter file (its `/**` entry merged under)."""
    data = load_yaml(params_file)
    merged: dict[str, Any] = {}
    for key in ("/**", node_name, f"/{node_name}"):
        entry = data.get(key)
        if entry is None:
            continue
        if not isinstance(entry, dict) or not isinstance(entry.get("ros__parameters"), dict):
            raise LaunchError(f"{params_file}: entry '{key}' has no 'ros__parameters' mapping")
        merged.update(entry["ros__parameters"])
    if not merged and data:
        raise LaunchError(f"{params_file}: no entry for node '{node_name}' (nor '/**')")
    return merged


def _node(entry: Any, index: int, where: str, default_policy: str) -> NodeSpec:
    here = f"{where}: nodes[{index}]"
    if not isinstance(entry, dict):
        raise LaunchError(f"{here}: expected a mapping")
    unknown = set(entry) - {"name", "module", "params", "parameters", "on_exit", "args"}
    if unknown:
        raise LaunchError(f"{here}: unknown keys {sorted(unknown)}")
    name, module = entry.get("name"), entry.get("module")
    if not isinstance(name, str) or not _NAME.match(name):
        raise LaunchError(f"{here}: 'name' must be a ROS node name, got {name!r}")
    if not isinstance(module, str) or not _MODULE.match(module):
        raise LaunchError(f"{here} ({name}): 'module' must be a Python module path, got {module!r}")
    parameters: dict[str, Any] = {}
    if entry.get("params") is not None:
        try:
            parameters.update(node_parameters(entry["params"], name))
        except LaunchError:
            raise
        except ConfigError as exc:
            raise LaunchError(f"{here} ({name}): {exc}") from exc
    overrides = entry.get("parameters") or {}
    if not isinstance(overrides, dict):
        raise LaunchError(f"{here} ({name}): 'parameters' must be a mapping")
    parameters.update(overrides)
    policy = entry.get("on_exit", default_policy)
    if policy not in POLICIES:
        raise LaunchError(f"{here} ({name}): on_exit must be one of {POLICIES}, got {policy!r}")
    args = entry.get("args") or []
    if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
        raise LaunchError(f"{here} ({name}): 'args' must be a list of strings")
    return NodeSpec(name, module, parameters, policy, tuple(args))


def load_graph(path: str | Path) -> GraphSpec:
    """Parse and validate a graph file (see the module docstring)."""
    source = config_path(str(path))
    try:
        data = load_yaml(source)
    except ConfigError as exc:
        raise LaunchError(str(exc)) from exc
    where = str(source)
    graph = data.get("graph") or {}
    if not isinstance(graph, dict):
        raise LaunchError(f"{where}: 'graph' must be a mapping")
    default_policy = graph.get("on_node_exit", "shutdown")
    if default_policy not in POLICIES:
        raise LaunchError(f"{where}: graph.on_node_exit must be one of {POLICIES}")
    transport = graph.get("transport", "udp")
    if transport not in TRANSPORTS:
        raise LaunchError(f"{where}: graph.transport must be one of {TRANSPORTS}: {transport!r}")
    entries = data.get("nodes")
    if not isinstance(entries, list) or not entries:
        raise LaunchError(f"{where}: 'nodes' must be a non-empty list")
    nodes = tuple(_node(e, i, where, default_policy) for i, e in enumerate(entries))
    names = [n.name for n in nodes]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise LaunchError(f"{where}: node names must be unique, repeated: {duplicates}")
    try:
        return GraphSpec(
            name=str(graph.get("name", source.stem)),
            nodes=nodes,
            max_restarts=int(graph.get("max_restarts", 3)),
            restart_delay_s=float(graph.get("restart_delay_s", 1.0)),
            shutdown_timeout_s=float(graph.get("shutdown_timeout_s", 10.0)),
            transport=transport,
            source=source,
        )
    except (TypeError, ValueError) as exc:
        raise LaunchError(f"{where}: bad value in 'graph': {exc}") from exc
