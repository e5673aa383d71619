"""`svip console`: the operator's console in the browser, over a running graph or one it starts."""

from __future__ import annotations

import argparse
import io
import os
import re
import signal
import threading
import time
from pathlib import Path

from svip.launch import LaunchError, Supervisor, domains, load_graph
from svip.launch.spec import GraphSpec, NodeSpec, node_parameters

CONSOLE_NODE = NodeSpec("console", "svip_planner.console_node")
CONSOLE_PARAMS = "nodes/console.yaml"
DEFAULT_GRAPH = "graphs/cell.yaml"
URL_LINE = re.compile(r"console at (http://\S+/)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Serve the operator's console on a local port (config/console.yaml: "
        "http://127.0.0.1:8080/; open it in a browser): the live 3D view of the cell (the cloud "
        "coloured by label, object boxes and frames, gripper centres, the arms posed by forward "
        "kinematics, the planned gripper paths), the scene graph, the plan's steps and their "
        "statuses, and the controls: reset the cell, a goal checked as you type, Plan, Execute "
        "and Stop (cancels the plan and holds the arms where they are). By default it joins "
        "the graph already running on this ROS_DOMAIN_ID (`svip launch graphs/cell.yaml`); "
        "--with-graph starts that graph with it, on a ROS domain no other graph of this host "
        "uses unless one is given (--domain-id, ROS_DOMAIN_ID), and stops both on Ctrl-C."
    )
    parser.add_argument(
        "--with-graph",
        nargs="?",
        const=DEFAULT_GRAPH,
        default=None,
        metavar="GRAPH",
        help=f"also start a graph file through the launcher (default {DEFAULT_GRAPH})",
    )
    parser.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="the ROS domain of the console (and of --with-graph's graph), used as given, with a "
        "warning when another graph of this host uses it (default: $ROS_DOMAIN_ID; with "
        "--with-graph and neither, a free one is picked and printed)",
    )
    parser.add_argument(
        "--port", type=int, default=None, help="the page's port (default: console.yaml's; 0: any)"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.PARAM=VALUE",
        help="a node parameter of the started graph or the console, e.g. sim_bridge.mode=lockstep",
    )
    parser.add_argument(
        "--screenshot",
        default=None,
        metavar="PNG",
        help="open the page in a headless browser once it shows the cell, write it to PNG, stop",
    )
    parser.add_argument(
        "--plan",
        default=None,
        metavar="GOAL",
        help="with --screenshot: press Plan for GOAL first, the shot shows the plan",
    )
    parser.add_argument(
        "--timeout", type=float, default=180.0, help="with --screenshot: give up after (s)"
    )
    parser.add_argument(
        "--bag",
        default=None,
        help="replay a recorded episode (a bag folder of svip demos) instead: no graph, a time "
        "slider over the episode, the scene graph at each time",
    )
    parser.add_argument(
        "--at", type=float, default=None, help="with --bag --screenshot: the episode's time (s)"
    )
    teleop = parser.add_argument_group(
        "teaching by teleoperation",
        "no graph: the cell of --task in this process, the Teleop folder's buttons drive its "
        "grippers, each saved episode is recorded as svip teleop records it",
    )
    teleop.add_argument("--teleop", metavar="DIR", help="record the episodes into DIR")
    teleop.add_argument("--task", help="the cell task (tasks.yaml; default the first)")
    teleop.add_argument("--setup", default="id", help="the task's setup (id)")
    teleop.add_argument("--seed", type=int, default=0, help="the first episode's seed (0)")
    teleop.add_argument("--keep-failed", action="store_true", help="keep failed episodes too")
    parser.add_argument("--log-dir", default=None, help="node logs (default: log/console/<time>)")


def parse_setting(text: str) -> tuple[str, str, object]:
    """'node.param=value' -> (node, param, value as YAML reads it); a ValueError names it."""
    import yaml

    key, sep, value = text.partition("=")
    node, dot, param = key.partition(".")
    if not sep or not dot or not node or not param:
        raise ValueError(f"--set {text!r}: expected NODE.PARAM=VALUE")
    return node, param, yaml.safe_load(value)


def console_spec(args: argparse.Namespace) -> GraphSpec:
    """The console node, after the nodes of --with-graph's graph, with --port and --set."""
    nodes: list[NodeSpec] = []
    name, shutdown = "console", 10.0
    if args.with_graph:
        graph = load_graph(args.with_graph)
        nodes, shutdown = list(graph.nodes), graph.shutdown_timeout_s
        name = f"{graph.name}+console"
    parameters = node_parameters(CONSOLE_PARAMS, CONSOLE_NODE.name)
    if args.port is not None:
        parameters["port"] = int(args.port)
    nodes.append(NodeSpec(CONSOLE_NODE.name, CONSOLE_NODE.module, parameters))
    by_name = {n.name: n for n in nodes}
    for text in args.set:
        node, param, value = parse_setting(text)
        if node not in by_name:
            raise ValueError(f"--set {text!r}: no node {node!r} (nodes: {', '.join(by_name)})")
        by_name[node].parameters[param] = value
    return GraphSpec(name=name, nodes=tuple(nodes), shutdown_timeout_s=shutdown)


def console_domain(args: argparse.Namespace, env: dict[str, str]) -> str | None:
    """Sets env's ROS_DOMAIN_ID for the console's nodes and says which (None: it joins the
    domain it was given by the environment, ROS's 0 when unset, and nothing needs saying).
    A graph started here goes on a free domain of this host (svip.launch.domains, held while
    this process lives) unless one is given, as `svip launch --random-domain` and GraphSession
    do, so that it never meets another graph's nodes; one given (--domain-id, else
    ROS_DOMAIN_ID) is used as given, with a warning when another graph uses it. ValueError for
    a --domain-id out of range, DomainError when no domain is free."""
    if args.domain_id is not None:
        if not 0 <= args.domain_id <= domains.MAX_DOMAIN:
            top = domains.MAX_DOMAIN
            raise ValueError(f"--domain-id must be in 0..{top}, got {args.domain_id}")
        env["ROS_DOMAIN_ID"] = str(args.domain_id)
    given = env.get("ROS_DOMAIN_ID", "").strip()
    if not args.with_graph:  # joins a running graph: where it was told
        return f"ROS_DOMAIN_ID={given}" if args.domain_id is not None else None
    if not given:
        domain = domains.hold_free_domain()
        env["ROS_DOMAIN_ID"] = str(domain)
        return (
            f"ROS_DOMAIN_ID={domain}: a free domain of this host, picked for the graph (its "
            f"clients: ROS_DOMAIN_ID={domain}, or --domain-id {domain})"
        )
    warning = None
    if given.isdigit():
        warning = domains.hold_given_domain(int(given), "unset ROS_DOMAIN_ID to have one picked")
    return f"ROS_DOMAIN_ID={given}, as given" + (f"; {warning}" if warning else "")


def console_url(log: Path, timeout_s: float, offset: int = 0) -> str:
    """The page's address, from the console node's log past `offset` (what an earlier run in
    the same folder wrote), within timeout_s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if log.is_file():
            with log.open("rb") as f:
                f.seek(offset)
                found = URL_LINE.search(f.read().decode(errors="replace"))
            if found:
                return found.group(1)
        time.sleep(0.2)
    raise TimeoutError(f"the console did not start within {timeout_s:.0f} s (log: {log})")


def take_screenshot(
    url: str, path: Path, goal: str | None, timeout_s: float, live: bool = True
) -> Path:
    """Open the page, wait until it shows a scene graph and a cloud (and GOAL's plan; a
    replay: the episode), save it."""
    from PIL import Image

    from svip.console.browser import console_page, field, status_text
    from svip.files import write_atomic

    with console_page(url, timeout_s=timeout_s) as page:
        deadline = time.monotonic() + timeout_s

        def wait(key: str, accept) -> None:
            while not accept(status_text(page, key)):
                if time.monotonic() > deadline:
                    raise TimeoutError(f"the page's {key} is still {status_text(page, key)!r}")
                time.sleep(0.2)

        wait("graph", lambda t: t.startswith("graph: G"))
        wait("scene", lambda t: " points" in t and not t.startswith("scene: 0 "))
        if not live:
            wait("replay", lambda t: t.startswith("replay: "))
        for close in page.locator(".mantine-Notification-closeButton").all():
            close.dispatch_event("click")  # the browser's own notices (software WebGL)
        if goal:
            field(page, "Goal").fill(goal)
            page.get_by_role("button", name="Plan").dispatch_event("click")
            wait("run", lambda t: t in ("run: planned",))
        shot = Image.open(io.BytesIO(page.screenshot(type="png"))).convert("RGB")
        # a palette of 256 colours: a third of the size, the same picture to the eye
        small = shot.quantize(256, method=Image.Quantize.MEDIANCUT)
        return write_atomic(path, lambda tmp: small.save(tmp, format="PNG", optimize=True))


def replay(args: argparse.Namespace) -> int:
    """The console page of a recorded episode, served from this process (no ROS)."""
    from svip.cell.objects import object_registry
    from svip.console.page import ConsolePage, PageOptions
    from svip.console.scene_view import LabelPalette
    from svip.console.settings import ConsoleSettings

    settings = ConsoleSettings.load()
    palette = LabelPalette(settings.label_colours, settings.other_colour, object_registry())
    options = PageOptions((), "", title="SViP console: replay", port=args.port, bag=args.bag)
    page = ConsolePage(settings, options, palette, controls=None)
    try:
        page.open_bag(args.bag)
        if page.replay is None:
            print(f"svip console: {page.status('message')}")
            return 2
        if args.at is not None:
            page.replay_slider.value = float(args.at)
            page.show_replay(float(args.at))
        print(f"replaying {args.bag} at {page.url} (Ctrl-C stops)", flush=True)
        if args.screenshot:
            path = take_screenshot(page.url, Path(args.screenshot), None, args.timeout, live=False)
            print(f"wrote {path}")
            return 0
        stop = threading.Event()
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        stop.wait()
        return 0
    finally:
        page.close()


def teleop(args: argparse.Namespace) -> int:
    """The console page of a teleoperation session, served from this process (no ROS): one
    episode after another, at seeds counting up from --seed, until Ctrl-C."""
    from svip.cell.objects import object_registry
    from svip.cell.setups import setup_names
    from svip.cell.tasks import task_spec
    from svip.console.page import ConsolePage, PageOptions
    from svip.console.scene_view import LabelPalette
    from svip.console.settings import ConsoleSettings
    from svip.console.teleop_panel import TeleopPanel
    from svip.teleop.record import TeleopRecorder, add_to_index
    from svip.teleop.terminal import Aborted

    task = task_spec(args.task)
    if args.setup not in setup_names(task.name):
        known = ", ".join(setup_names(task.name))
        print(f"svip console: task {task.name} has no setup {args.setup!r} (its setups: {known})")
        return 2
    out = Path(args.teleop)
    out.mkdir(parents=True, exist_ok=True)
    settings = ConsoleSettings.load()
    palette = LabelPalette(settings.label_colours, settings.other_colour, object_registry())
    options = PageOptions((), "", title="SViP console: teleoperation", port=args.port)
    page = ConsolePage(settings, options, palette, controls=None)
    recorder = TeleopRecorder(task.name)
    panel = TeleopPanel(page, recorder.settings.keys)
    stop = threading.Event()

    def stopping(*_: object) -> None:
        stop.set()
        panel.events.put("discard")

    signal.signal(signal.SIGINT, stopping)
    signal.signal(signal.SIGTERM, stopping)
    print(f"teleoperation console at {page.url} (Ctrl-C stops)", flush=True)
    seed = args.seed
    try:
        while not stop.is_set():
            path = out / f"episode_{seed:04d}"
            if path.exists():
                seed += 1
                continue
            page.show_message(f"episode {task.name} {args.setup} seed {seed}")
            try:
                episode = recorder.record(args.setup, seed, path, panel.drive, args.keep_failed)
            except Aborted:
                if not stop.is_set():
                    page.show_message(f"seed {seed}: discarded")
                continue
            add_to_index(out, episode)
            page.show_message(episode.describe(task.name))
            print(episode.describe(task.name), flush=True)
            seed += 1
        return 0
    finally:
        recorder.close()
        page.close()


def run(args: argparse.Namespace) -> int:
    if args.teleop:
        if args.with_graph or args.bag:
            print("svip console: --teleop drives a cell of its own; leave --with-graph, --bag out")
            return 2
        return teleop(args)
    if args.screenshot and Path(args.screenshot).suffix.lower() != ".png":
        print(f"svip console: --screenshot must name a .png file, got {args.screenshot}")
        return 2
    if args.bag:
        if args.with_graph:
            print("svip console: --bag replays a recorded episode; leave --with-graph out")
            return 2
        return replay(args)
    env = dict(os.environ)
    try:
        spec = console_spec(args)
        domain = console_domain(args, env)
    except (LaunchError, ValueError, domains.DomainError) as exc:
        print(f"svip console: {exc}")
        return 2
    root = Path(__file__).resolve().parents[3]
    stamp = time.strftime("%Y%m%d-%H%M%S")
    log_dir = Path(args.log_dir) if args.log_dir else root / "log" / "console" / stamp
    supervisor = Supervisor(spec, log_dir, env=env)
    if domain:
        supervisor.say(domain)
    if not args.screenshot:
        signal.signal(signal.SIGINT, supervisor.request_stop)
        signal.signal(signal.SIGTERM, supervisor.request_stop)
        return supervisor.run()
    log = log_dir / f"{CONSOLE_NODE.name}.log"
    offset = log.stat().st_size if log.is_file() else 0
    supervisor.start()
    stop = threading.Event()
    watcher = threading.Thread(target=supervisor.watch, args=(stop,), daemon=True)
    watcher.start()
    try:
        url = console_url(log, args.timeout, offset)
        path = take_screenshot(url, Path(args.screenshot), args.plan, args.timeout)
        print(f"wrote {path}")
        return 0
    except (TimeoutError, FileNotFoundError) as exc:
        print(f"svip console: {exc}")
        return 1
    finally:
        stop.set()
        watcher.join(timeout=5)
        supervisor.stop()
