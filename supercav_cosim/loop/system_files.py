"""The loop's system files for one scenario and law: ``SupercavLoop.ssp`` (SSP 1.0) and ``OspSystemStructure.xml``
(libcosim's), beside the FMUs, from the loop's system (:func:`~.simulation.loop_system`) by :mod:`..cosim.ssp`."""
from __future__ import annotations

from pathlib import Path

from ..cosim.ssp import write_osp_config, write_ssp
from .scenario import ScenarioError, load_scenario
from .simulation import loop_system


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
