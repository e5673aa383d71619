"""The graph file: which nodes to start, with which parameters, and what to do when one dies.

A graph file is YAML:

    graph:
      name: cell                 # shown in logs
      on_node_exit: shutdown     # shutdown | restart | ignore: default policy for a node that dies
      max_restarts: 3            # per node, for the restart policy
      restart_delay_s: 1.0
      shutdown_timeout_s: 10.0   # grace period after SIGINT before SIGTERM, then SIGKILL
      transport: udp             # udp | shared_memory: how the nodes' DDS data goes (below)
      socket_buffer_mb: 4        # udp: the nodes' socket buffers (default: the system's)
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
`socket_buffer_mb` sizes the send and receive buffers of the nodes' UDP sockets (Fast DDS's
`sockets_size`; the kernel caps them at net.core.rmem_max / wmem_max): with the system's
default (208 KB on Debian) a burst of large clouds overflows them (`svip bench cloud-latency`).

A graph may place its nodes on named hosts (docs/decisions.md: the graph across hosts):

    graph:
      discovery: static_peers    # multicast (default) | static_peers | server
      discovery_server: {host: planner, port: 11811}   # for `server` (port default 11811)
    hosts:
      cell: {address: 192.168.10.11}                    # a machine
      models: {address: 10.250.3.2, netns: svip-models} # or a network namespace of this one
    nodes:
      - {name: sim_bridge, module: svip_sim_bridge.bridge_node, host: cell}

With a `hosts` section every node names its host, and none without one. A host with `netns`
is a network namespace of the machine the launcher runs on (`ip netns exec`, root only): its
nodes are started from here. A host without one is a machine: its nodes are started on it
(`svip launch GRAPH --host NAME`). Discovery, the same for every node and client of the graph
(`discovery_env`): `multicast` changes nothing (Fast DDS's multicast discovery on the
subnet); `static_peers` lists every host's address in ROS_STATIC_PEERS (unicast discovery,
each participant probing each host); `server` points ROS_DISCOVERY_SERVER at a Fast DDS
discovery server that the launcher of the server's host runs as the node `discovery_server`.
"""

from __future__ import annotations

import importlib.util
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from svip.config import ConfigError, config_path, load_yaml

POLICIES = ("shutdown", "restart", "ignore")
TRANSPORTS = ("udp", "shared_memory")
DISCOVERIES = ("multicast", "static_peers", "server")
DISCOVERY_SERVER_NODE = "discovery_server"  # the node the launcher adds for `server`
DISCOVERY_SERVER_PORT = 11811  # Fast DDS's default discovery server port
_ADDRESS = re.compile(r"^[A-Za-z0-9][A-Za-z0-9.:-]*$")  # an IPv4/IPv6 address or a host name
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
    host: str | None = None


@dataclass(frozen=True)
class HostSpec:
    name: str
    address: str
    netns: str | None = None  # a network namespace of this machine, else a machine of its own


@dataclass(frozen=True)
class GraphSpec:
    name: str
    nodes: tuple[NodeSpec, ...]
    max_restarts: int = 3
    restart_delay_s: float = 1.0
    shutdown_timeout_s: float = 10.0
    transport: str = "udp"
    socket_buffer_mb: int | None = None
    source: Path | None = None
    hosts: dict[str, HostSpec] = field(default_factory=dict)
    discovery: str = "multicast"
    discovery_server: tuple[str, int] | None = None  # (host, port) for `server`

    def discovery_env(self) -> dict[str, str]:
        """The environment every participant of the graph needs to discover the others, its
        nodes and its clients alike, on whichever host (see the module docstring)."""
        if self.discovery == "static_peers":
            return {"ROS_STATIC_PEERS": ";".join(h.address for h in self.hosts.values())}
        if self.discovery == "server":
            host, port = self.discovery_server
            return {"ROS_DISCOVERY_SERVER": f"{_url_host(self.hosts[host].address)}:{port}"}
        return {}

    def on_hosts(self, names: list[str] | tuple[str, ...] | None = None) -> GraphSpec:
        """The part of the graph a launcher starts here: the nodes on the hosts `names`, or by
        default (None) every node of a graph without hosts and, in a graph with hosts, the
        nodes of its network namespaces (a LaunchError when some are on machines: they are
        started there, each machine given its own --host)."""
        if not self.hosts:
            if names:
                raise LaunchError(f"graph {self.name}: it has no hosts section, --host {names}")
            return self
        if names is None:
            remote = sorted({n.host for n in self.nodes if self.hosts[n.host].netns is None})
            if remote:
                raise LaunchError(
                    f"graph {self.name}: nodes on the machines {remote} are started on each of "
                    f"them (svip launch GRAPH --host NAME); name the hosts started here"
                )
            return self
        unknown = sorted(set(names) - set(self.hosts))
        if unknown:
            raise LaunchError(f"graph {self.name}: no host {unknown} (has {sorted(self.hosts)})")
        nodes = tuple(n for n in self.nodes if n.host in names)
        if not nodes:
            raise LaunchError(f"graph {self.name}: no node on the hosts {list(names)}")
        return replace(self, nodes=nodes)


def _url_host(address: str) -> str:
    return f"[{address}]" if ":" in address else address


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


def _findable(module: str) -> bool:
    """False only where the module's top package is here and the module is not in it (a name
    cut short, as in a truncated graph file); a package only the node's host or environment has
    is not checked."""
    top = module.split(".", 1)[0]
    try:
        if importlib.util.find_spec(top) is None or top == module:
            return True
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent package that does not import here
        return True


def _node(entry: Any, index: int, where: str, default_policy: str) -> NodeSpec:
    here = f"{where}: nodes[{index}]"
    if not isinstance(entry, dict):
        raise LaunchError(f"{here}: expected a mapping")
    unknown = set(entry) - {"name", "module", "params", "parameters", "on_exit", "args", "host"}
    if unknown:
        raise LaunchError(f"{here}: unknown keys {sorted(unknown)}")
    name, module = entry.get("name"), entry.get("module")
    if not isinstance(name, str) or not _NAME.match(name):
        raise LaunchError(f"{here}: 'name' must be a ROS node name, got {name!r}")
    if not isinstance(module, str) or not _MODULE.match(module):
        raise LaunchError(f"{here} ({name}): 'module' must be a Python module path, got {module!r}")
    if not _findable(module):
        raise LaunchError(f"{here} ({name}): no module {module!r} in its package")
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
    host = entry.get("host")
    if host is not None and not isinstance(host, str):
        raise LaunchError(f"{here} ({name}): 'host' must be a host name, got {host!r}")
    return NodeSpec(name, module, parameters, policy, tuple(args), host)


def _hosts(data: Any, where: str) -> dict[str, HostSpec]:
    if data is None:
        return {}
    if not isinstance(data, dict) or not data:
        raise LaunchError(f"{where}: 'hosts' must be a mapping of host names to entries")
    hosts = {}
    for name, entry in data.items():
        here = f"{where}: hosts.{name}"
        if not isinstance(name, str) or not _NAME.match(name):
            raise LaunchError(f"{here}: a host name is a letter then letters, digits or _")
        if not isinstance(entry, dict):
            raise LaunchError(f"{here}: expected a mapping with 'address' (and 'netns')")
        unknown = set(entry) - {"address", "netns"}
        if unknown:
            raise LaunchError(f"{here}: unknown keys {sorted(unknown)}")
        address, netns = entry.get("address"), entry.get("netns")
        if not isinstance(address, str) or not _ADDRESS.match(address):
            raise LaunchError(f"{here}: 'address' must be an IP address or a host name")
        if netns is not None and (not isinstance(netns, str) or not _ADDRESS.match(netns)):
            raise LaunchError(f"{here}: 'netns' must be a network namespace name, got {netns!r}")
        hosts[name] = HostSpec(name, address, netns)
    addresses = [h.address for h in hosts.values()]
    repeated = sorted({a for a in addresses if addresses.count(a) > 1})
    if repeated:
        raise LaunchError(f"{where}: hosts share the addresses {repeated}")
    return hosts


def _placed(
    nodes: tuple[NodeSpec, ...], hosts: dict[str, HostSpec], graph: dict, where: str
) -> tuple[tuple[NodeSpec, ...], str, tuple[str, int] | None]:
    """The nodes checked against the hosts, with the discovery server's node added; the
    discovery mode and the server's (host, port)."""
    discovery = graph.get("discovery", "multicast")
    if discovery not in DISCOVERIES:
        raise LaunchError(f"{where}: graph.discovery must be one of {DISCOVERIES}: {discovery!r}")
    if not hosts:
        placed = sorted(n.name for n in nodes if n.host is not None)
        if placed:
            raise LaunchError(f"{where}: nodes {placed} name a host, and there is no 'hosts'")
        if discovery != "multicast" or graph.get("discovery_server") is not None:
            raise LaunchError(f"{where}: graph.discovery {discovery!r} needs a 'hosts' section")
        return nodes, discovery, None
    for n in nodes:
        if n.host is None:
            raise LaunchError(f"{where}: node {n.name} has no 'host' (the graph has hosts)")
        if n.host not in hosts:
            raise LaunchError(f"{where}: node {n.name}: no host {n.host!r} (has {sorted(hosts)})")
    server = graph.get("discovery_server")
    if discovery != "server":
        if server is not None:
            raise LaunchError(f"{where}: graph.discovery_server without discovery: server")
        return nodes, discovery, None
    if not isinstance(server, dict) or server.get("host") not in hosts:
        raise LaunchError(
            f"{where}: discovery: server needs graph.discovery_server: {{host: one of "
            f"{sorted(hosts)}, port: {DISCOVERY_SERVER_PORT}}}, got {server!r}"
        )
    port = server.get("port", DISCOVERY_SERVER_PORT)
    if not isinstance(port, int) or not 1 <= port <= 65535 or set(server) - {"host", "port"}:
        raise LaunchError(f"{where}: graph.discovery_server: bad entry {server!r}")
    if any(n.name == DISCOVERY_SERVER_NODE for n in nodes):
        raise LaunchError(f"{where}: the node name {DISCOVERY_SERVER_NODE} is the launcher's")
    address = hosts[server["host"]].address
    node = NodeSpec(
        DISCOVERY_SERVER_NODE,
        "svip.launch.discovery_server",
        on_exit="restart",  # clients that lost it find it again at the same address
        args=("--address", address, "--port", str(port)),
        host=server["host"],
    )
    return (node, *nodes), discovery, (server["host"], port)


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
    buffer_mb = graph.get("socket_buffer_mb")
    if buffer_mb is not None and (
        transport != "udp" or not isinstance(buffer_mb, int) or not 1 <= buffer_mb <= 1024
    ):
        raise LaunchError(
            f"{where}: graph.socket_buffer_mb is 1-1024 (MB) with transport udp, got {buffer_mb!r}"
        )
    entries = data.get("nodes")
    if not isinstance(entries, list) or not entries:
        raise LaunchError(f"{where}: 'nodes' must be a non-empty list")
    nodes = tuple(_node(e, i, where, default_policy) for i, e in enumerate(entries))
    hosts = _hosts(data.get("hosts"), where)
    nodes, discovery, server = _placed(nodes, hosts, graph, where)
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
            socket_buffer_mb=buffer_mb,
            source=source,
            hosts=hosts,
            discovery=discovery,
            discovery_server=server,
        )
    except (TypeError, ValueError) as exc:
        raise LaunchError(f"{where}: bad value in 'graph': {exc}") from exc
