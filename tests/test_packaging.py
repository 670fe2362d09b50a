"""The package as users install it: a wheel in a fresh virtual environment, run from an empty folder with the
source tree gone; shipped scenarios and campaigns by name; no machine paths or run output in what a run writes
or in the repository; the fault onset in metrics.json."""
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile

import pytest
from fmpy import read_model_description
from paths import ROOT

from supercav_cosim.loop.catalog import shipped
from supercav_cosim.loop.description import LOOP
from supercav_cosim.loop.foreign import REFERENCE
from supercav_cosim.reports.figures import wrapped_title

MODELS = [*LOOP.models, REFERENCE.model]   # the loop's FMUs and the reference block (a foreign controller's loop)


def _tracked() -> list[str]:
    r = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip("not a git checkout")
    return r.stdout.splitlines()


# ---------------------------------------------------------------------------------------------
# Installed from a wheel
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python, console script, empty folder): the wheel of a copy of the tracked sources, installed in a fresh
    virtual environment; the copy is deleted before anything runs."""
    base = tmp_path_factory.mktemp("installed")
    src = base / "src"
    for rel in _tracked():
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    r = subprocess.run(pip + ["wheel", "--no-deps", "-w", str(base / "dist"), str(src)], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    wheel = next((base / "dist").glob("supercav_cosim-*.whl"))
    shutil.rmtree(src)
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    r = subprocess.run([str(python), "-m", "pip", "--disable-pip-version-check", "-q", "install", str(wheel)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    empty = base / "empty"
    empty.mkdir()
    return python, venv / "bin" / "supercav-cosim", empty, wheel


def _run(cmd, cwd, timeout=600):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    return subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def test_the_wheel_carries_the_slaves_the_scenarios_and_the_native_sources(installed):
    names = zipfile.ZipFile(installed[3]).namelist()
    for rel in ("fmu_src", "scenarios", "scenarios/campaigns"):
        files = sorted(p.name for p in (ROOT / rel).glob("*.*"))
        assert files and all(f"supercav_cosim/_shipped/{rel}/{f}" in names for f in files), rel
    native = sorted(p.name for p in (ROOT / "supercav_cosim" / "fmi" / "native").glob("*.[ch]"))
    assert "shim.h" in native and "fmi3_functions.c" in native and any(n.startswith("shim_") for n in native)
    for name in native:   # every source the build compiles: the shim's files and both function tables
        assert f"supercav_cosim/fmi/native/{name}" in names, name
    # and every Python module of the package, its rooms and the laws' and blocks' files included
    for module in sorted((ROOT / "supercav_cosim").rglob("*.py")):
        assert module.relative_to(ROOT).as_posix() in names, module
    assert "supercav_cosim/cosim/native/stepper.c" in names   # the C master compiles it on first use
    assert not any(n.startswith(("build/", "results/", "tests/")) for n in names)


def test_one_version_string(installed, fmus, fmus3):
    """supercav_cosim/__init__.py's __version__ is the only one: the installed distribution's, the FMUs' and the
    generation tool's come from it (the build writes it; the slave, vendored into the FMUs, has none), and
    pyproject.toml declares the version dynamic."""
    try:
        import tomllib
    except ImportError:   # Python 3.10 (a dependency there)
        import tomli as tomllib

    import supercav_cosim
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert "version" not in project and "version" in project["dynamic"]
    python = installed[0]
    r = _run([python, "-c", "import importlib.metadata as m; print(m.version('supercav-cosim'))"], installed[2])
    assert r.stdout.strip() == supercav_cosim.__version__, r.stderr
    md = read_model_description(str(fmus["SupercavitatingVehicle"]))
    md3 = read_model_description(str(fmus3["SupercavitatingVehicle"]))
    assert md.version == supercav_cosim.__version__ == md3.version
    assert md.version and f"supercav-cosim {supercav_cosim.__version__}" in md.generationTool
    assert sum(p.read_text(encoding="utf-8").count(f'"{supercav_cosim.__version__}"')
               for p in (ROOT / "supercav_cosim").rglob("*.py")) == 1   # the literal appears once


@pytest.fixture(scope="module")
def installed_build(installed):
    """The empty folder after ``python -m supercav_cosim.build`` of the installed package ran in it."""
    python, _, empty, _ = installed
    r = _run([python, "-m", "supercav_cosim.build", "--quiet"], empty)
    assert r.returncode == 0, r.stderr
    return empty / "build"


def test_installed_build_and_run_from_an_empty_folder(installed, installed_build):
    python, script, empty, _ = installed
    assert installed_build == empty / "build"
    for f in [f"{m}.fmu" for m in MODELS] + ["SupercavLoop.ssp", "OspSystemStructure.xml"]:
        assert (installed_build / f).stat().st_size > 0, f
    r = _run([python, "-m", "supercav_cosim.run", "paper_step_faults", "--out", "results", "--quiet"], empty)
    assert r.returncode == 0, r.stderr
    folder = empty / "results" / "paper_step_faults"
    assert sorted(p.name for p in folder.iterdir()) == ["backstepping.csv", "ftc.csv", "metrics.json"]
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["scenario"] == "paper_step_faults" and metrics["engine"] == "cosim"
    assert metrics["laws"]["ftc"]["outcome"] == "ok"
    # the console script mirrors the modules
    r = _run([script, "run", "--list"], empty)
    assert r.returncode == 0 and all(name in r.stdout for name in ("paper_step_faults", "fault_grid"))
    # the FMI 3.0 FMUs: built beside them, and the same CSV bytes
    r = _run([python, "-m", "supercav_cosim.run", "paper_step_faults", "--fmi", "3", "--out", "results3", "--quiet"],
             empty)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (empty / "build" / "fmi3").glob("*.fmu")) == sorted(f"{m}.fmu" for m in MODELS)
    for law in ("ftc", "backstepping"):
        assert (empty / "results3" / "paper_step_faults" / f"{law}.csv").read_bytes() == \
            (folder / f"{law}.csv").read_bytes()


def test_installed_commands_find_their_shipped_inputs(installed, tmp_path):
    python, script, empty, _ = installed
    code = ("from supercav_cosim import build, trim\n"
            "from supercav_cosim.analysis import gain_search\n"
            "from supercav_cosim.campaigns.schema import load_campaign\n"
            "from supercav_cosim.loop.scenario import load_scenario\n"
            "from supercav_cosim.reports import beyond_the_paper, reproduction\n"
            "for c in ('fault_grid', 'limits_fault_grid', 'monte_carlo', 'limits_monte_carlo'):\n"
            "    assert load_campaign(c).scenario_source in ('paper_step_faults', 'limits_step_faults'), c\n"
            "for s in (build.DEFAULT_SCENARIO, gain_search.DEFAULT_SCENARIO, beyond_the_paper.LIMITS_SCENARIO,\n"
            "          trim.DEFAULT_SCENARIO, *reproduction.PAPER_SCENARIOS):\n"
            "    load_scenario(s)\n")
    r = _run([python, "-c", code], empty)
    assert r.returncode == 0, r.stderr
    # a campaign of the user's own, on a shipped scenario named by its name, through the console script
    (tmp_path / "mine.toml").write_text('scenario = "paper_step_faults"\nlaws = ["ftc"]\n[grid]\n'
                                        '"simulation.stop" = [0.2]\n', encoding="utf-8")
    r = _run([script, "campaign", "mine.toml", "--out", "c", "--engine", "monolithic", "--quiet", "--workers", "1"],
             tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "c" / "campaign.json").read_text())["campaign"] == "mine.toml"
    case = json.loads(next((tmp_path / "c" / "cases").glob("*/metrics.json")).read_text())
    assert case["scenario"] == "paper_step_faults"


def test_the_fmus_of_the_installed_package_equal_the_checkout_s(installed_build, fmus):
    """modelDescription.xml (but its generation time) and every vendored source file are the same bytes."""

    def contents(fmu):
        with zipfile.ZipFile(fmu) as z:
            out = {n: z.read(n) for n in z.namelist()
                   if n == "modelDescription.xml" or (n.startswith("resources/") and n.endswith(".py"))
                   or n == "resources/variables.tsv"}
        out["modelDescription.xml"] = re.sub(rb'generationDateAndTime="[^"]*"', b"", out["modelDescription.xml"])
        return out

    for model in MODELS:
        mine, theirs = contents(fmus[model]), contents(installed_build / f"{model}.fmu")
        assert len(mine) > 10 and mine.keys() == theirs.keys(), model
        assert [n for n in mine if mine[n] != theirs[n]] == [], model


# ---------------------------------------------------------------------------------------------
# Names, labels and bad names
# ---------------------------------------------------------------------------------------------
def test_run_records_the_scenario_as_given(tmp_path):
    shutil.copy(ROOT / "scenarios" / "paper_step_nominal.toml", tmp_path / "mine.toml")
    for given, label in (("mine.toml", "mine.toml"), ("paper_step_nominal", "paper_step_nominal")):
        r = _run([sys.executable, "-m", "supercav_cosim.run", given, "--out", "r", "--engine", "monolithic",
                  "--quiet", "--set", "simulation.stop=0.1"], tmp_path)
        assert r.returncode == 0, r.stderr
        folder = "mine" if given == "mine.toml" else given
        m = json.loads((tmp_path / "r" / folder / "metrics.json").read_text())
        assert m["scenario"] == label
        assert str(tmp_path) not in json.dumps(m) and str(ROOT) not in json.dumps(m)


@pytest.mark.parametrize("module,kind", [("run", "scenario"), ("campaign", "campaign")])
def test_an_unknown_name_is_one_line_listing_the_shipped_names_and_exit_2(tmp_path, module, kind):
    r = _run([sys.executable, "-m", f"supercav_cosim.{module}", "paper_step_fault", "--out", "out"], tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "paper_step_fault" in lines[0] and "Traceback" not in r.stderr
    assert all(name in lines[0] for name in shipped(kind))
    assert not (tmp_path / "out").exists()


def test_the_listing_shows_every_shipped_scenario_and_campaign_with_its_description(tmp_path):
    r = _run([sys.executable, "-m", "supercav_cosim.run", "--list"], tmp_path)
    assert r.returncode == 0, r.stderr
    for kind in ("scenario", "campaign"):
        for name in shipped(kind):
            line = next(row for row in r.stdout.splitlines() if row.split()[:1] == [name])
            assert len(line.split()) > 3, line   # a description follows the name


def test_a_campaign_records_no_path_it_was_not_given(tmp_path):
    from supercav_cosim.campaigns.runner import run_campaign
    from supercav_cosim.campaigns.schema import load_campaign
    from supercav_cosim.reports.campaign_summary import summarise
    (tmp_path / "sub").mkdir()
    shutil.copy(ROOT / "scenarios" / "paper_step_nominal.toml", tmp_path / "base.toml")
    (tmp_path / "sub" / "c.toml").write_text('scenario = "../base.toml"\n[grid]\n"simulation.stop" = [0.2]\n',
                                             encoding="utf-8")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        campaign = load_campaign("sub/c.toml")
        run_campaign(campaign, "out", workers=1, engine="monolithic")
        summarise("out", campaign)
    finally:
        os.chdir(cwd)
    assert campaign.source == "sub/c.toml" and campaign.scenario_source == "base.toml"
    for f in (tmp_path / "out").rglob("*"):
        if f.suffix in (".json", ".csv", ".md"):
            assert str(tmp_path) not in f.read_text(), f
    case = json.loads(next((tmp_path / "out" / "cases").glob("*/metrics.json")).read_text())
    assert case["scenario"] == "base.toml"


# ---------------------------------------------------------------------------------------------
# The repository
# ---------------------------------------------------------------------------------------------
def test_no_tracked_file_holds_the_checkout_s_path():
    r = subprocess.run(["git", "grep", "-l", "-F", str(ROOT)], cwd=ROOT, capture_output=True, text=True)
    if r.returncode == 128 or not _tracked():
        pytest.skip("not a git checkout")
    assert r.stdout.split() == []


RUN_OUTPUT = [r"(^|/)cases/", r"(^|/)campaign\.json$", r"\.whl$", r"^build/", r"^results/", r"^dist/",
              r"\.egg-info/", r"(^|/)__pycache__/", r"^\.setuptools-build/"]


def test_no_tracked_file_is_run_output():
    bad = [f for f in _tracked() if any(re.search(p, f) for p in RUN_OUTPUT)]
    assert bad == []


def test_the_run_output_patterns_catch_what_runs_write():
    # the patterns above, checked against paths that commands write (so the test cannot pass by matching nothing)
    written = ["docs/campaigns/x/cases/0123abcd/metrics.json", "docs/campaigns/x/campaign.json", "pyflakes.whl",
               "build/SupercavLoop.ssp", "results/paper_step_faults/ftc.csv"]
    assert all(any(re.search(p, f) for p in RUN_OUTPUT) for f in written)
    assert not any(re.search(p, "docs/campaigns/x/cases.csv") for p in RUN_OUTPUT)


# ---------------------------------------------------------------------------------------------
# The fault onset and the figures
# ---------------------------------------------------------------------------------------------
def test_limits_step_faults_counts_from_the_faults_at_5_s(tmp_path):
    from supercav_cosim.runs.result_files import write_results
    from supercav_cosim.runs.scenario_run import run_scenario
    folder = write_results(tmp_path, run_scenario("limits_step_faults", "monolithic", overrides=[
        "simulation.stop=5.5", 'simulation.laws=["ftc_constrained"]']))
    m = json.loads((folder / "metrics.json").read_text())["laws"]["ftc_constrained"]
    assert m["fault_onset"] == 5.0   # the rate limits from t = 0 are the actuators', not a fault
    assert [w["window"][0] for w in m["max_abs_error"]] == [5.0]   # +0 s; +1 s and +3 s lie beyond the stop


def test_a_grid_case_reports_each_fault_s_onset():
    """A limits_fault_grid case moves the fin's loss of effectiveness to 10 s; the scenario's other faults (the
    fin's bias, both of the cavitator's) still start at 5 s, so the first fault is at 5 s."""
    from supercav_cosim.campaigns.cases import cases, overrides
    from supercav_cosim.campaigns.schema import load_campaign
    from supercav_cosim.loop.scenario import load_scenario
    campaign = load_campaign("limits_fault_grid")
    values = next(v for v in cases(campaign) if v["faults.fin.effectiveness.onset"] == 10.0)
    s = load_scenario(campaign.scenario, overrides(campaign, values))
    assert s.fault_onsets == {"faults.fin.effectiveness": 10.0, "faults.fin.bias": 5.0,
                              "faults.cavitator.effectiveness": 5.0, "faults.cavitator.bias": 5.0}
    assert s.fault_onset == 5.0
    alone = load_scenario(campaign.scenario, overrides(campaign, values) + [
        "faults.fin.bias.enabled=false", "faults.cavitator.effectiveness.enabled=false",
        "faults.cavitator.bias.enabled=false"])
    assert alone.fault_onset == 10.0


def test_a_grid_case_s_row_says_each_fault_s_onset():
    from supercav_cosim.analysis.metrics import law_metrics
    from supercav_cosim.campaigns.table import _flatten
    from supercav_cosim.loop.scenario import load_scenario
    from supercav_cosim.loop.simulation import simulate
    s = load_scenario("limits_step_faults",
                      ["faults.fin.effectiveness.onset=10.0", "simulation.stop=0.01", 'simulation.laws=["ftc"]'])
    row = _flatten(law_metrics(simulate(s, "ftc", "monolithic"), s, "ftc"))
    assert row["fault_onset"] == 5.0 and row["fault_onset.faults.fin.effectiveness"] == 10.0
    assert row["fault_onset.faults.cavitator.bias"] == 5.0 and "fault_onset.faults.fin.rate_limit" not in row


def test_a_figure_title_is_wrapped_not_cut():
    text = "limits_step_faults: " + "a long description of a scenario, " * 12 + "its last words"
    title = wrapped_title(text, 80)
    assert " ".join(title.split()) == " ".join(text.split()) and title.endswith("its last words")
    assert all(len(line) <= 80 for line in title.splitlines()) and len(title.splitlines()) > 2


def test_run_plot_marks_the_fault_onset_of_limits_step_faults_at_5_s(tmp_path, monkeypatch):
    import matplotlib.axes

    from supercav_cosim.loop.scenario import load_scenario
    from supercav_cosim.loop.simulation import simulate
    from supercav_cosim.reports.figures import scenario_figure
    marks = []
    real = matplotlib.axes.Axes.axvline
    monkeypatch.setattr(matplotlib.axes.Axes, "axvline", lambda self, x=0, *a, **k: (marks.append(x),
                                                                                       real(self, x, *a, **k))[1])
    s = load_scenario("limits_step_faults", ["simulation.stop=5.2", 'simulation.laws=["ftc_constrained"]'])
    scenario_figure(tmp_path / "f.png", s, {"ftc_constrained": simulate(s, "ftc_constrained", "monolithic")})
    assert marks and set(marks) == {5.0}


# ---------------------------------------------------------------------------------------------
# The README
# ---------------------------------------------------------------------------------------------
def _quick_start() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    sections = re.split(r"^## ", text, flags=re.M)
    assert sections[1].startswith("Quick start\n"), "the README's first section is the quick start"
    return sections[1].rstrip().splitlines()[1:]


def test_the_readme_starts_with_a_quick_start_of_at_most_ten_lines():
    lines = [line for line in _quick_start() if line.strip()]
    assert 0 < len(lines) <= 10
    commands = [line.split("#")[0].strip() for line in lines if line.startswith("    ")]
    assert [c.split()[:3] for c in commands[:3]] == [["pip", "install", "."], ["python", "-m", "supercav_cosim.build"],
                                                     ["python", "-m", "supercav_cosim.run"]]


def test_the_readme_quick_start_runs_as_written_in_the_installed_package(installed, tmp_path):
    """Its python commands, in the installed package, from an empty folder: the plot it says to look at exists."""
    python = installed[0]
    commands = [line.split("#")[0].split() for line in _quick_start() if line.startswith("    python ")]
    for cmd in commands:
        r = _run([python, *cmd[1:]], tmp_path)
        assert r.returncode == 0, (cmd, r.stderr)
    shown = next(w for line in _quick_start() if line.startswith("    xdg-open") for w in line.split()[1:2])
    assert (tmp_path / shown).stat().st_size > 10_000


def test_the_readme_tells_no_history():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    history = re.findall(r"(?i)\b(?:before issue|after issue|issue \d+|this session|used to"
                         r"|was \d[\d.]* ?(?:us|MB|s)\b)", text)
    assert history == []


def test_the_build_refuses_a_slave_whose_registration_is_not_its_variables_table():
    """The slave registers with pythonfmu the rows of its block's variables table; pythonfmu's own
    modelDescription.xml (which the build discards) must list them, else the build stops."""
    from supercav_cosim.fmi.errors import BuildError
    from supercav_cosim.fmi.packaging import _check_registration
    from supercav_cosim.fmi.variables import variables
    from supercav_cosim.model.blocks.plant_block import PlantBlock

    def xml(rows):
        return ("<fmiModelDescription><ModelVariables>" + "".join(
            f'<ScalarVariable name="{n}" valueReference="{vr}" causality="{c}" variability="{v}"/>'
            for n, vr, c, v in rows) + "</ModelVariables></fmiModelDescription>").encode()

    rows = [(v.name, v.vr, v.causality, v.variability) for v in variables(PlantBlock)]
    _check_registration(xml(rows), PlantBlock, "SupercavitatingVehicle")
    swapped = rows[:2][::-1] + rows[2:]
    for wrong in (rows[:-1], swapped, [(n, vr, "input" if c == "output" else c, v) for n, vr, c, v in rows]):
        with pytest.raises(BuildError, match="SupercavitatingVehicle: the variables the slave registered"):
            _check_registration(xml(wrong), PlantBlock, "SupercavitatingVehicle")
