"""Build the FMUs of the loop and the system files:
python -m supercav_cosim.build [--out DIR] [--scenario S] [--law L] [--runtime bundled|system] [--fmi 2|3]

Writes one FMU per component of the loop (``SupercavitatingVehicle.fmu``, ``SensorFaultInjector.fmu``,
``AdaptiveFTCController.fmu``, ``ActuatorFaultInjector.fmu``, from the slaves in ``fmu_src/``, by
:mod:`.fmi.packaging`) and, for one scenario and law, ``SupercavLoop.ssp`` and
``OspSystemStructure.xml`` (:mod:`.loop.system_files`).  ``--fmi 3`` builds the same
four blocks as FMI 3.0 co-simulation FMUs instead, into ``build/fmi3/`` unless ``--out`` says otherwise, with
``SupercavLoop.ssp`` of them (no OSP file: libcosim has no FMI 3.0); ``--fmi 2``, the default, builds the FMI 2.0
ones only.  Exit status 2 for a bad scenario or option, 1 when an FMU cannot be built.
"""
from __future__ import annotations

import argparse
import sys

from .fmi.packaging import FMI_VERSIONS, BuildError
from .fmi.runtime import RUNTIMES
from .loop.fmus import build_fmus, fmu_folder
from .loop.scenario import ScenarioError, load_scenario
from .loop.system_files import write_system_files

#: the shipped scenario the system files carry unless --scenario names another
DEFAULT_SCENARIO = "paper_step_faults"


def main(argv: list[str] | None = None, prog: str = "python -m supercav_cosim.build") -> int:
    p = argparse.ArgumentParser(prog=prog, description="Build the FMUs, SupercavLoop.ssp and OspSystemStructure.xml.")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: ./build, and ./build/fmi3 with --fmi 3)")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, metavar="SCENARIO",
                   help="scenario whose parameters the SSP and OSP files carry: a file or a shipped scenario's name "
                        f"(default: {DEFAULT_SCENARIO})")
    p.add_argument("--law", default="ftc", help="control law of the system files: ftc (default), backstepping, "
                   "ftc_constrained or ftc_active (one of the scenario's laws)")
    p.add_argument("--runtime", choices=RUNTIMES, default="bundled",
                   help="bundled (default): each FMU carries its Python runtime and runs on any Linux x86-64 with "
                        "glibc; system: the FMUs load this interpreter from where it is installed")
    p.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=2,
                   help="the FMI version of the FMUs: 2 (default; FMI 2.0 only) or 3 (FMI 3.0 co-simulation)")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    out = args.out if args.out is not None else str(fmu_folder(args.fmi))
    try:
        scenario = load_scenario(args.scenario)  # a bad scenario or law fails before anything is written
        if args.law not in scenario.laws:
            raise ScenarioError(args.scenario, "--law", args.law, f"the scenario's laws are {list(scenario.laws)}")
        build_fmus(out, quiet=args.quiet, runtime=args.runtime, fmi_version=args.fmi)
        write_system_files(out, args.scenario, args.law, quiet=args.quiet, fmi_version=args.fmi)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BuildError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
