"""Hosts emulated on one machine: Linux network namespaces on a private bridge (root only).

`NetnsLab(["cell", "models", "planner"])` makes one network namespace per host and one more
holding a bridge, a veth pair from each host's namespace to the bridge, each host an address
of a private /24 of its own (10.250-254.x.0/24, drawn at random: only these namespaces see it),
its loopback up. Multicast is switched off on the hosts' interfaces: whatever discovers across
them must do it by unicast, as on networks that drop multicast. Nothing is added to the
namespace the lab is made from. `close()` (or leaving the `with`) ends whatever still runs in
the lab's namespaces (processes started there, so by whoever made the lab) and deletes them,
also after a failure half-way through making them.

`why_not()` says why a lab cannot be made here (not root, no `ip`, namespaces refused), or
None.
"""

from __future__ import annotations

import contextlib
import os
import random
import secrets
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass

PREFIX = "svip"  # every namespace a lab makes is named svip-<tag>-<host>


@dataclass(frozen=True)
class LabHost:
    name: str
    netns: str
    address: str
    interface: str


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    run = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if check and run.returncode != 0:
        raise OSError(f"ip {' '.join(args)}: {run.stderr.strip() or run.returncode}")
    return run


def why_not() -> str | None:
    """Why network namespaces cannot be made here, or None when they can."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2) on this machine"
    probe = f"{PREFIX}-probe-{secrets.token_hex(3)}"
    made = _ip("netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"ip netns add refused: {made.stderr.strip()}"
    _ip("netns", "del", probe, check=False)
    return None


class NetnsLab:
    def __init__(self, hosts: list[str] | tuple[str, ...]) -> None:
        if not hosts or len(set(hosts)) != len(hosts) or len(hosts) > 250:
            raise ValueError(f"a lab needs 1-250 distinct host names, got {list(hosts)}")
        self.tag = secrets.token_hex(3)
        self.subnet = f"10.{random.randint(250, 254)}.{random.randint(0, 255)}"
        self.switch = f"{PREFIX}-{self.tag}-sw"
        self.hosts = {
            name: LabHost(name, f"{PREFIX}-{self.tag}-{name}", f"{self.subnet}.{i + 1}", "eth0")
            for i, name in enumerate(hosts)
        }
        self._made: list[str] = []
        try:
            self._make()
        except BaseException:
            self.close()
            raise

    def _make(self) -> None:
        self._add(self.switch)
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.switch, "link", "set", "br0", "up")
        for i, host in enumerate(self.hosts.values()):
            self._add(host.netns)
            port = f"p{i}"
            _ip(
                "link", "add", f"v{self.tag}{i}", "netns", host.netns, "type", "veth",
                "peer", "name", port, "netns", self.switch,
            )  # fmt: skip
            _ip("-n", host.netns, "link", "set", f"v{self.tag}{i}", "name", host.interface)
            _ip("-n", self.switch, "link", "set", port, "master", "br0")
            _ip("-n", self.switch, "link", "set", port, "up")
            _ip("-n", host.netns, "addr", "add", f"{host.address}/24", "dev", host.interface)
            _ip("-n", host.netns, "link", "set", host.interface, "multicast", "off")
            _ip("-n", host.netns, "link", "set", host.interface, "up")
            _ip("-n", host.netns, "link", "set", "lo", "up")

    def _add(self, name: str) -> None:
        _ip("netns", "add", name)
        self._made.append(name)

    def exec_prefix(self, host: str) -> list[str]:
        """The command prefix that runs a program on `host` (in its namespace)."""
        return ["ip", "netns", "exec", self.hosts[host].netns]

    def pids(self) -> list[int]:
        """The processes running in the lab's namespaces now."""
        found: list[int] = []
        for name in self._made:
            run = _ip("netns", "pids", name, check=False)
            found += [int(p) for p in run.stdout.split() if p.isdigit()]
        return found

    def close(self, grace_s: float = 5.0) -> None:
        """End what still runs in the lab (SIGTERM, then SIGKILL after grace_s), delete its
        namespaces; safe to call twice."""
        for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 2.0)):
            left = self.pids()
            if not left:
                break
            for pid in left:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, sig)
            deadline = time.monotonic() + wait_s
            while self.pids() and time.monotonic() < deadline:
                time.sleep(0.05)
        while self._made:
            _ip("netns", "del", self._made.pop(), check=False)

    def __enter__(self) -> NetnsLab:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
