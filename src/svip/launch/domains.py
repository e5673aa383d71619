"""A free ROS domain on this host, held for a graph's life (no ROS import here).

A domain is taken when a DDS participant on this host uses it. Fast DDS binds its UDP ports by
the RTPS well-known-port formula (RTPS 2.x, 9.6.1.1; Fast DDS's PortParameters, whose defaults
these are): for domain d and participant p (0, 1, ... on one host), discovery multicast
PB + DG*d + d0, user multicast PB + DG*d + d2, discovery unicast PB + DG*d + d1 + PG*p, user
unicast PB + DG*d + d3 + PG*p. Every port of domain d lies in [PB + DG*d, PB + DG*(d+1)), so a
UDP socket bound to a local port in that range (/proc/net/udp, /proc/net/udp6) says the domain
is in use. (Under the LOCALHOST discovery range a participant binds only its two unicast ports,
under SUBNET the discovery multicast port as well. Its shared-memory files in /dev/shm do not
name the domain.) Only this network namespace's sockets are seen: a node in another namespace
(svip.launch.netns) is not.

Two pickers started at the same moment would both see the same domain free: each takes an
flock on the domain's file in a per-user folder (lock_dir) and holds it while its graph lives;
the lock goes with its process (a file left by a dead process is not held and blocks nothing).
The holder's pid is written in the file, so that a process started by the holder (`svip
launch` by a test, a node by the launcher) takes the domain for its own.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import random
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

PORT_BASE = 7400  # PB
DOMAIN_GAIN = 250  # DG
PARTICIPANT_GAIN = 2  # PG
OFFSETS = {"d0": 0, "d1": 10, "d2": 1, "d3": 11}
MAX_DOMAIN = 232  # the highest domain whose ports are below 65536
# The domains picked from: not 0 (every ROS process with no ROS_DOMAIN_ID is there), and none
# above 101: with Linux's default ephemeral range (32768-60999, ip_local_port_range) a domain
# above 101 has ports among those any program's socket may be given, and 101 keeps 54
# participants below it (ROS 2's "About Domain ID": 0-101 are safe).
DOMAINS = range(1, 102)
PROC_UDP = (Path("/proc/net/udp"), Path("/proc/net/udp6"))


class DomainError(RuntimeError):
    """No free ROS domain among those asked for."""


def discovery_multicast_port(domain: int) -> int:
    return PORT_BASE + DOMAIN_GAIN * domain + OFFSETS["d0"]


def user_multicast_port(domain: int) -> int:
    return PORT_BASE + DOMAIN_GAIN * domain + OFFSETS["d2"]


def discovery_unicast_port(domain: int, participant: int) -> int:
    return PORT_BASE + DOMAIN_GAIN * domain + OFFSETS["d1"] + PARTICIPANT_GAIN * participant


def user_unicast_port(domain: int, participant: int) -> int:
    return PORT_BASE + DOMAIN_GAIN * domain + OFFSETS["d3"] + PARTICIPANT_GAIN * participant


def domain_of_port(port: int) -> int | None:
    """The domain whose port range holds `port` (None: below 7400 or above domain 232's)."""
    domain, _ = divmod(port - PORT_BASE, DOMAIN_GAIN)
    return domain if port >= PORT_BASE and domain <= MAX_DOMAIN else None


def parse_proc_udp(text: str) -> list[tuple[int, int]]:
    """(local port, socket inode) of each socket of a /proc/net/udp or udp6 table."""
    out = []
    for line in text.splitlines()[1:]:
        fields = line.split()
        if len(fields) < 10 or ":" not in fields[1]:
            continue
        out.append((int(fields[1].rsplit(":", 1)[1], 16), int(fields[9])))
    return out


def udp_sockets(paths: tuple[Path, ...] = PROC_UDP) -> list[tuple[int, int]]:
    """(local port, inode) of every UDP socket of this network namespace."""
    out = []
    for path in paths:
        with contextlib.suppress(OSError):
            out += parse_proc_udp(path.read_text())
    return out


def _ancestors(pid: int) -> list[int]:
    """pid, its parent, its parent's parent, ... up to init."""
    chain = []
    while pid > 1 and pid not in chain:
        chain.append(pid)
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            break
        pid = int(stat.rsplit(")", 1)[1].split()[1])
    return chain


def _socket_inodes(pids: list[int]) -> set[int]:
    inodes = set()
    for pid in pids:
        with contextlib.suppress(OSError):
            for fd in os.scandir(f"/proc/{pid}/fd"):
                with contextlib.suppress(OSError):
                    target = os.readlink(fd.path)
                    if target.startswith("socket:["):
                        inodes.add(int(target[8:-1]))
    return inodes


def ports_in_use(mine: bool = False) -> dict[int, list[int]]:
    """Domain -> the local UDP ports of its range bound on this host, sorted; `mine`: also
    those of this process and its ancestors (left out by default: a test's own client node,
    the launcher's parent, are not another graph)."""
    sockets = udp_sockets()
    own = set() if mine else _socket_inodes(_ancestors(os.getpid()))
    found: dict[int, set[int]] = {}
    for port, inode in sockets:
        domain = domain_of_port(port)
        if domain is not None and inode not in own:
            found.setdefault(domain, set()).add(port)
    return {d: sorted(p) for d, p in found.items()}


def lock_dir() -> Path:
    """The per-user folder of the domains' lock files ($XDG_RUNTIME_DIR/svip-ros-domains, else
    <tmp>/svip-ros-domains-<uid>), made private if new."""
    runtime = os.environ.get("XDG_RUNTIME_DIR", "")
    if runtime and Path(runtime).is_dir():
        path = Path(runtime) / "svip-ros-domains"
    else:
        path = Path(tempfile.gettempdir()) / f"svip-ros-domains-{os.getuid()}"
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    return path


@dataclass
class DomainLease:
    """Domain `domain` held by this process (its lock file flocked) until release() or exit."""

    domain: int
    path: Path
    _fd: int | None = field(default=None, repr=False)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the flock
            self._fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.release()


def _lock_path(domain: int) -> Path:
    return lock_dir() / f"domain-{domain}.lock"


def try_lock(domain: int) -> DomainLease | None:
    """The domain's lock, or None when another open file holds it (another process, or
    another lease of this one)."""
    path = _lock_path(domain)
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            return None
        raise
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return DomainLease(domain, path, fd)


def lock_holder(domain: int) -> int | None:
    """The pid written by the process that holds the domain's lock (None: nobody holds it);
    0 when held by a process that has not written its pid yet."""
    lease = try_lock(domain)
    if lease is not None:
        lease.release()
        return None
    try:
        return int(_lock_path(domain).read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 0


def claim_free_domain(
    candidates: range | list[int] = DOMAINS, rng: random.Random | None = None
) -> DomainLease:
    """A free domain among `candidates` (in a random order), locked: no port of its range
    bound on this host, and no other picker holding it. DomainError when none is."""
    order = list(candidates)
    (rng or random.Random()).shuffle(order)
    busy = ports_in_use(mine=True)
    held = 0
    for domain in order:
        if domain in busy:
            continue
        lease = try_lock(domain)
        if lease is None:
            held += 1
            continue
        if domain in ports_in_use(mine=True):  # bound since the first look
            lease.release()
            continue
        return lease
    raise DomainError(
        f"no free ROS domain among {describe(candidates)} on this host "
        f"({len(order) - held} with UDP ports bound, {held} held by other pickers; "
        f"lock files in {lock_dir()})"
    )


_HELD: list[DomainLease] = []  # leases this process keeps until it exits


def hold_free_domain(candidates: range | list[int] = DOMAINS) -> int:
    """A free domain (claim_free_domain), held until this process exits."""
    lease = claim_free_domain(candidates)
    _HELD.append(lease)
    return lease.domain


def in_use_by_others(domain: int) -> str | None:
    """Why `domain` is in use by another graph on this host (bound ports, a lock held by
    another process than this one and its ancestors), or None when it is not; a domain whose
    lock this process or an ancestor holds is its own."""
    holder = lock_holder(domain)
    if holder is not None and holder in _ancestors(os.getpid()):
        return None
    reasons = []
    ports = ports_in_use().get(domain, [])
    if ports:
        shown = ", ".join(str(p) for p in ports[:6]) + (", ..." if len(ports) > 6 else "")
        reasons.append(f"UDP ports {shown} bound")
    if holder is not None:
        reasons.append(f"held by pid {holder}" if holder else "held by another picker")
    return "; ".join(reasons) or None


def hold_given_domain(domain: int, remedy: str) -> str | None:
    """A domain given explicitly, held by this process as a picked one is (when nobody holds
    it, so that pickers leave it alone), and the warning when another graph uses it, naming
    `remedy` (how the command picks a free one); None when none does."""
    why = in_use_by_others(domain)
    lease = try_lock(domain)
    if lease is not None:
        _HELD.append(lease)
    if why is None:
        return None
    return (
        f"warning: ROS domain {domain} is in use on this host ({why}): this graph's nodes will "
        f"meet that graph's; {remedy}"
    )


def describe(candidates: range | list[int]) -> str:
    if isinstance(candidates, range) and candidates.step == 1 and len(candidates) > 2:
        return f"{candidates.start}-{candidates.stop - 1}"
    return ", ".join(str(d) for d in candidates)
