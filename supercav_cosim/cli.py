"""The ``supercav-cosim`` console script: one subcommand per command module.

    supercav-cosim build|run|campaign|report|tuning|beyond|trim|score [options]

``supercav-cosim run ...`` is ``python -m supercav_cosim.run ...`` (same options, same exit status); the
modules stay the entry points that scripts name.
"""
from __future__ import annotations

import importlib
import sys

#: subcommand -> what it does (its module is supercav_cosim.<subcommand>)
COMMANDS = {
    "build": "build the FMUs and the SSP/OSP system files",
    "run": "run scenarios (a file or a shipped name; --list shows them)",
    "campaign": "run a fault campaign (a file or a shipped name)",
    "report": "the paper's figures and docs/REPRODUCTION.md",
    "tuning": "tune ftc_constrained's gains; --robustness",
    "beyond": "docs/BEYOND.md: the laws under actuator limits",
    "trim": "level-flight trims with one actuator locked: the feasibility map",
    "score": "score a controller FMU on the fault-tolerance benchmark (docs/BENCHMARK.md)",
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    return "usage: supercav-cosim COMMAND [options]   (supercav-cosim COMMAND --help)\n\ncommands:\n" + "\n".join(
        f"  {name:<{width}}  {what}" for name, what in COMMANDS.items())


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"supercav-cosim: unknown command {command!r} (expected one of {', '.join(COMMANDS)})", file=sys.stderr)
        return 2
    module = importlib.import_module(f"{__package__}.{command}")
    return module.main(rest, prog=f"supercav-cosim {command}")


if __name__ == "__main__":
    sys.exit(main())
