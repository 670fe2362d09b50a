"""Checkpoint and resume of a whole co-simulation (supercav_cosim/cosim/checkpoint.py; run --checkpoint FILE
--checkpoint-at T, run --resume FILE): the resumed run writes the uninterrupted run's CSV bytes, and a
checkpoint from another scenario, other overrides or another FMU build is refused with one line, exit 2 and
nothing written."""
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from paths import ROOT

from supercav_cosim.cosim.checkpoint import Checkpoint, read_file, write_file


def _run(tmp, fmus, *args):
    fmu_dir = next(iter(fmus.values())).parent
    return subprocess.run([sys.executable, "-m", "supercav_cosim.run", *args, "--fmu-dir", str(fmu_dir), "--quiet"],
                          cwd=tmp, capture_output=True, text=True, timeout=600,
                          env=os.environ | {"PYTHONPATH": str(ROOT)})


@pytest.fixture(scope="module")
def checkpointed(fmus, tmp_path_factory):
    """paper_step_faults (both laws, 12 s) run whole with a checkpoint at 7.5 s, after the faults' onset."""
    tmp = tmp_path_factory.mktemp("checkpoint")
    r = _run(tmp, fmus, "paper_step_faults", "--set", "simulation.stop=12", "--out", "whole",
             "--checkpoint", "ck.zip", "--checkpoint-at", "7.5")
    assert r.returncode == 0, r.stderr
    return tmp


def test_a_resumed_run_writes_the_uninterrupted_runs_csv_bytes(fmus, checkpointed):
    checkpoints = read_file(checkpointed / "ck.zip")
    assert sorted(checkpoints) == ["backstepping", "ftc"]
    assert all(c.time == 7.5 and c.step == 7500 and c.rows.shape[0] == 7500 for c in checkpoints.values())
    r = _run(checkpointed, fmus, "paper_step_faults", "--set", "simulation.stop=12", "--out", "resumed",
             "--resume", "ck.zip")
    assert r.returncode == 0, r.stderr
    for law in ("ftc", "backstepping"):
        whole = (checkpointed / "whole" / "paper_step_faults" / f"{law}.csv").read_bytes()
        assert (checkpointed / "resumed" / "paper_step_faults" / f"{law}.csv").read_bytes() == whole, law


def _another_build(src: Path, dest: Path) -> None:
    """The checkpoint as if taken with another build of the plant FMU: its GUID changed."""
    checkpoints = read_file(src)
    for c in checkpoints.values():
        c.guids["plant"] = "another-build"
    write_file(dest, checkpoints)


@pytest.mark.parametrize("case, args, says", [
    ("another scenario", ["paper_step_nominal", "--set", "simulation.stop=12"], "taken in another system"),
    ("other overrides", ["paper_step_faults", "--set", "simulation.stop=12", "--set", "plant.sigma=0.031"],
     "taken in another system"),
    ("another grid", ["paper_step_faults", "--set", "simulation.stop=13"], "taken in another system"),
    ("another FMU build", ["paper_step_faults", "--set", "simulation.stop=12"], "another build of plant"),
    ("not a checkpoint", ["paper_step_faults", "--set", "simulation.stop=12"], "not a readable checkpoint file"),
    ("a truncated checkpoint", ["paper_step_faults", "--set", "simulation.stop=12"], "not a "),
])
def test_a_checkpoint_from_elsewhere_is_refused_with_one_line(fmus, checkpointed, case, args, says):
    name = "ck.zip"
    if case == "another FMU build":
        name = "other_build.zip"
        _another_build(checkpointed / "ck.zip", checkpointed / name)
    elif case == "not a checkpoint":
        name = "junk.zip"
        (checkpointed / name).write_bytes(b"junk")
    elif case == "a truncated checkpoint":
        name = "truncated.zip"
        data = (checkpointed / "ck.zip").read_bytes()
        (checkpointed / name).write_bytes(data[: len(data) // 2])
    out = f"refused_{case.replace(' ', '_')}"
    r = _run(checkpointed, fmus, *args, "--out", out, "--resume", name)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {name}: ") and says in lines[0], r.stderr
    assert not (checkpointed / out).exists()


def test_a_checkpoint_file_is_a_zip_of_npz_archives_read_without_pickles(checkpointed):
    with zipfile.ZipFile(checkpointed / "ck.zip") as z:
        assert sorted(z.namelist()) == ["backstepping.npz", "ftc.npz"]
        c = Checkpoint.from_bytes(z.read("ftc.npz"))
    assert set(c.states) == {"sensors", "controller", "faults", "plant"}
    assert all(s.startswith(b"supercav-state\n\0") for s in c.states.values())   # the FMUs' own header


def test_checkpoint_options_are_checked(fmus, tmp_path):
    r = _run(tmp_path, fmus, "paper_step_faults", "--checkpoint", "ck.zip")
    assert r.returncode == 2 and "go together" in r.stderr
    r = _run(tmp_path, fmus, "paper_step_faults", "--checkpoint", "ck.zip", "--checkpoint-at", "30")
    assert r.returncode == 2 and "not within" in r.stderr and not (tmp_path / "ck.zip").exists()
    r = _run(tmp_path, fmus, "paper_step_faults", "--resume", "ck.zip", "--master", "python")
    assert r.returncode == 2 and "C master" in r.stderr
