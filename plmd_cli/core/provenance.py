"""Where a run record came from: enough to tell two runs apart and to rerun one.

Every run folder that `plmd report` reads (evaluate, navigate) carries this block, so a table can
say when its cells come from different machines, code versions or command lines.
"""

from __future__ import annotations

import os
import platform
import sys
import time


def cpu_model() -> str:
    """The CPU's model name (Linux /proc/cpuinfo), else its architecture. Machines with one host
    name (each VM here is "vm") differ several-fold in speed, so a timed record names its CPU."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """The machine block every record and benchmark carries: host name, architecture, CPU model, cores."""
    return {"node": platform.node(), "cpu": platform.processor() or platform.machine(), "cpu_model": cpu_model(),
            "cpus": os.cpu_count()}


def provenance(device: str | None = None) -> dict:
    """{"command", "plmd_version", "python", "machine", "device", "started"} of this process."""
    from plmd_cli import __version__

    return {
        "command": ["plmd", *sys.argv[1:]] if sys.argv and sys.argv[0].endswith(("plmd", "__main__.py")) else list(sys.argv),
        "plmd_version": __version__,
        "python": platform.python_version(),
        "machine": machine() | {"system": platform.system(), "processor": platform.machine()},
        "device": device or "cpu",
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
