"""The graph's Fast DDS discovery server (`graph.discovery: server`), run by the launcher as the
node `discovery_server` on its host: `python -m svip.launch.discovery_server --address A
--port P` becomes Fast DDS's `fast-discovery-server` (installed with the ROS wheels, beside
this interpreter) with server id 0, the one ROS_DISCOVERY_SERVER=A:P names. The launcher's
ROS arguments (`--ros-args ...`) are not its business and are dropped."""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

BINARY = "fast-discovery-server"


def binary() -> str:
    """The server's executable: beside this interpreter (the venv's bin), else on PATH."""
    beside = Path(sys.executable).parent / BINARY
    if beside.is_file():
        return str(beside)
    found = shutil.which(BINARY)
    if found is None:
        raise SystemExit(f"{BINARY} not found beside {sys.executable} nor on PATH (ROS wheels)")
    return found


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in argv:
        argv = argv[: argv.index("--ros-args")]
    parser = argparse.ArgumentParser(prog="discovery_server", description=__doc__)
    parser.add_argument("--address", required=True, help="address to listen on (the host's)")
    parser.add_argument("--port", type=int, default=11811, help="UDP port (default 11811)")
    args = parser.parse_args(argv)
    command = [binary(), "-i", "0", "-l", args.address, "-p", str(args.port)]
    print(" ".join(command), flush=True)
    os.execv(command[0], command)


if __name__ == "__main__":
    main()
