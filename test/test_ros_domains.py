"""svip.launch.domains: a free ROS domain of this host, by the RTPS port formula read against
/proc/net/udp with a real rclpy node on the domain, and per-domain locks between pickers in
separate processes (two at once never get the same; a dead one's lock file blocks nothing)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest
from conftest import wait_for

from svip.launch import domains

pytestmark = pytest.mark.graph

NODE = textwrap.dedent(
    """
    import rclpy
    rclpy.init()
    node = rclpy.create_node("domain_probe")
    print("up", flush=True)
    try:
        rclpy.spin(node)
    except BaseException:
        pass
    """
)

# a picker in a process of its own: it claims a domain among those given when told to go (a
# line on stdin), prints it (or the error), and holds it until its stdin closes
PICKER = textwrap.dedent(
    """
    import sys
    from svip.launch import domains
    candidates = [int(d) for d in sys.argv[1:]]
    print("ready", flush=True)
    sys.stdin.readline()
    try:
        lease = domains.claim_free_domain(candidates)
    except domains.DomainError as exc:
        print(f"none: {exc}", flush=True)
    else:
        print(f"got {lease.domain}", flush=True)
    sys.stdin.read()
    """
)


def test_the_port_formula_is_the_rtps_well_known_one():
    # RTPS 2.x 9.6.1.1 with its defaults (PB 7400, DG 250, PG 2, d0 0, d1 10, d2 1, d3 11)
    assert domains.discovery_multicast_port(0) == 7400
    assert domains.user_multicast_port(0) == 7401
    assert domains.discovery_unicast_port(0, 0) == 7410
    assert domains.user_unicast_port(0, 0) == 7411
    assert domains.discovery_unicast_port(7, 3) == 7400 + 1750 + 10 + 6
    assert domains.user_unicast_port(101, 0) == 32661
    for domain in (0, 1, 57, 101, 232):
        first, last = 7400 + 250 * domain, 7400 + 250 * domain + 249
        assert domains.domain_of_port(first) == domains.domain_of_port(last) == domain
    assert domains.domain_of_port(7399) is None and domains.domain_of_port(65535) == 232
    assert list(domains.DOMAINS) == list(range(1, 102))
    # /proc/net/udp's local address is IP:PORT in hex, the inode the tenth column
    table = (
        "  sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid  "
        "timeout inode ref pointer drops\n"
        " 1: 00000000:1CF2 00000000:0000 07 00000000:00000000 00:00000000 00000000  0 0 "
        "4242 2 0000000000000000 0\n"
    )
    assert domains.parse_proc_udp(table) == [(0x1CF2, 4242)]


def test_a_domain_with_a_live_node_is_taken_and_free_again_after_it(tmp_path):
    lease = domains.claim_free_domain()
    domain = lease.domain
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_LOG_DIR": str(tmp_path)}
    node = subprocess.Popen(
        [sys.executable, "-c", NODE], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        assert node.stdout.readline() == "up\n"
        ports = wait_for(
            lambda: domains.ports_in_use().get(domain), 30, f"the node's ports on domain {domain}"
        )
        # the participant's discovery and user unicast ports (participant 0, or the next free)
        assert any((p - domains.discovery_unicast_port(domain, 0)) % 2 == 0 for p in ports)
        assert all(domains.domain_of_port(p) == domain for p in ports)
        lease.release()  # the node alone keeps it taken now
        assert "UDP ports" in domains.in_use_by_others(domain)
        warning = domains.hold_given_domain(domain, "--random-domain picks a free one")
        assert f"ROS domain {domain} is in use" in warning and "--random-domain" in warning
        domains._HELD.pop().release()
        with pytest.raises(domains.DomainError, match="1 with UDP ports bound"):
            domains.claim_free_domain([domain])
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=30)
    wait_for(lambda: domain not in domains.ports_in_use(), 30, f"domain {domain} unbound")
    with domains.claim_free_domain([domain]) as again:
        assert again.domain == domain


def pickers(count: int, candidates: list[int]) -> list[subprocess.Popen]:
    command = [sys.executable, "-c", PICKER, *map(str, candidates)]
    pipes = {"stdin": subprocess.PIPE, "stdout": subprocess.PIPE, "text": True}
    procs = [subprocess.Popen(command, **pipes) for _ in range(count)]
    for p in procs:
        assert p.stdout.readline() == "ready\n"
    return procs


def test_two_pickers_at_once_never_get_the_same_domain():
    with domains.claim_free_domain() as a, domains.claim_free_domain() as b:
        candidates = [a.domain, b.domain]
    # both free now: four pickers told at once to take one of the two
    procs = pickers(4, candidates)
    try:
        for p in procs:
            p.stdin.write("go\n")
            p.stdin.flush()
        answers = sorted(p.stdout.readline().strip() for p in procs)
    finally:
        for p in procs:
            p.stdin.close()
            p.wait(timeout=30)
    got = [a for a in answers if a.startswith("got ")]
    assert sorted(got) == sorted(f"got {d}" for d in candidates), answers
    assert all("held by other pickers" in a for a in answers if a.startswith("none"))


def test_the_lock_file_of_a_dead_picker_blocks_nothing():
    with domains.claim_free_domain() as lease:
        domain = lease.domain
    (proc,) = pickers(1, [domain])
    proc.stdin.write("go\n")
    proc.stdin.flush()
    assert proc.stdout.readline().strip() == f"got {domain}"
    assert domains.lock_holder(domain) == proc.pid
    with pytest.raises(domains.DomainError, match="1 held by other pickers"):
        domains.claim_free_domain([domain])
    proc.kill()  # no clean-up: its lock file stays, with its pid
    proc.wait()
    assert (domains.lock_dir() / f"domain-{domain}.lock").read_text() == f"{proc.pid}\n"
    assert domains.lock_holder(domain) is None
    with domains.claim_free_domain([domain]) as again:
        assert again.domain == domain
