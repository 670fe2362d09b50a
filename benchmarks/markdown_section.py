"""Write one benchmark's section of docs/PERFORMANCE.md, leaving the other benchmarks' sections as they are.

Each section sits between ``<!-- begin NAME -->`` and ``<!-- end NAME -->``; a benchmark run with
``--markdown FILE`` replaces its own section (or appends it) and writes the file atomically.
"""
import os
import platform
import time
from pathlib import Path

HEADER = """# Performance

Measured figures, each section written by the command it names (`--markdown docs/PERFORMANCE.md`). The
machine is shared and has two cores: figures move by 10-20 % from run to run; ratios measured in the same
run are what the targets are about.
"""


def machine() -> str:
    """One line naming the machine: cores, Python, date (no path, no host name)."""
    return (f"{os.cpu_count()} cores, Python {platform.python_version()}, {platform.machine()}, "
            f"{time.strftime('%Y-%m-%d')}")


def write_section(path: Path, name: str, body: str) -> None:
    path = Path(path)
    begin, end = f"<!-- begin {name} -->", f"<!-- end {name} -->"
    text = path.read_text(encoding="utf-8") if path.exists() else HEADER
    section = f"{begin}\n{body.strip()}\n{end}"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + section + rest.split(end, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
