"""Build the FMUs of the loop and the system files:
python -m supercav_cosim.build [--out DIR] [--scenario S] [--law L] [--runtime bundled|system] [--fmi 2|3]

Writes one FMU per component of the loop (``SupercavitatingVehicle.fmu``, ``SensorFaultInjector.fmu``,
``AdaptiveFTCController.fmu``, ``ActuatorFaultInjector.fmu``, from the slaves in ``fmu_src/``, by
:mod:`.fmi.packaging`) and, for one scenario and law, ``SupercavLoop.ssp`` and
``OspSystemStructure.xml`` (by :mod:`.cosim.ssp`, from the loop of :mod:`.loop`).  ``--fmi 3`` builds the same
four blocks as FMI 3.0 co-simulation FMUs instead, into ``build/fmi3/`` unless ``--out`` says otherwise, with
``SupercavLoop.ssp`` of them (no OSP file: libcosim has no FMI 3.0); ``--fmi 2``, the default, builds the FMI 2.0
ones only.  Exit status 2 for a bad scenario or option, 1 when an FMU cannot be built.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .cosim.ssp import write_osp_config, write_ssp
from .fmi.packaging import FMI_VERSIONS, BuildError, build_fmu
from .fmi.runtime import RUNTIMES
from .loop import loop_system
from .loop_fmus import build_fmus, fmu_folder, fmus_are_current
from .scenario import ScenarioError, load_scenario

__all__ = ["build_fmu", "build_fmus", "fmus_are_current", "write_system_files", "main"]


def write_system_files(out: str | Path, scenario_path: str | Path, law: str, quiet: bool = True,
                       fmi_version: int = 2) -> tuple[Path, Path | None]:
    """Write ``SupercavLoop.ssp`` and ``OspSystemStructure.xml`` into ``out`` for one scenario and law.

    Parameters
    ----------
    out : str or Path
        The folder that holds the FMUs (:func:`~.fmus.build_fmus`); the files are written beside them.
    scenario_path : str or Path
        The scenario whose parameters the files carry: a file or a shipped scenario's name.
    law : str
        The control law of the controller component.
    quiet : bool
        Print nothing; otherwise one line per file.
    fmi_version : {2, 3}
        The FMI version of the FMUs in ``out``: for 3.0 no OSP configuration is written (libcosim reads FMI 2.0
        only).

    Returns
    -------
    tuple
        The SSP archive and the OSP configuration (None for FMI 3.0).

    Raises
    ------
    ScenarioError
        A bad scenario, a law that is not one of its laws, or a scenario that names its own FMUs.
    """
    out = Path(out)
    scenario = load_scenario(scenario_path)
    if law not in scenario.laws:
        raise ScenarioError(str(scenario_path), "--law", law, f"the scenario's laws are {list(scenario.laws)}")
    if scenario.fmus:
        raise ScenarioError(str(scenario_path), "fmus", dict(scenario.fmus), "the system files use the built FMUs")
    system = loop_system(scenario, law, out)
    desc = f"{scenario.name}, law {law}: {scenario.description}".strip()
    ssp = write_ssp(out / "SupercavLoop.ssp", system, "SupercavLoop", scenario.start, scenario.stop, scenario.step,
                    " ".join(desc.split()))
    osp = None
    if fmi_version == 2:
        osp = write_osp_config(out / "OspSystemStructure.xml", system, scenario.start, scenario.stop, scenario.step)
    if not quiet:
        print("\n".join(f"built {p}" for p in (ssp, osp) if p is not None))
    return ssp, osp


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
