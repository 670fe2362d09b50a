"""The master's stepping loop in C (supercav_cosim/cosim/native/stepper.c) against the Python loop, its
reference: the same bytes on every shipped scenario (divergences included), failures reported as the Python
loop reports them, Ctrl-C, threads, and a clear error without a compiler."""
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from paths import ROOT

from supercav_cosim.cosim import stepper
from supercav_cosim.cosim.execution import run_system
from supercav_cosim.cosim.system import CosimError
from supercav_cosim.loop.scenario import load_scenario
from supercav_cosim.loop.simulation import Diverged, simulate

SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def _outcome(scenario, law, fmu_dir, master, coupling=None):
    """(outcome, time of divergence, trajectory bytes, shape)."""
    try:
        tr = simulate(scenario, law, "cosim", coupling=coupling, fmu_dir=fmu_dir, master=master)
        return "ok", None, tr.columns, tr.data.tobytes()
    except Diverged as d:
        return f"diverged: {d.reason}", d.time, d.trajectory.columns, d.trajectory.data.tobytes()


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_the_c_loop_gives_the_python_loops_bytes_on_every_shipped_scenario(fmus, path):
    """Every law of the scenario, through its own coupling; a law that leaves the envelope (limits_step_faults'
    paper FTC) must leave it at the same step with the same partial rows."""
    fmu_dir = next(iter(fmus.values())).parent
    scenario = load_scenario(path)
    for law in scenario.laws:
        python = _outcome(scenario, law, fmu_dir, "python")
        assert _outcome(scenario, law, fmu_dir, "c") == python, (path.stem, law)


def test_the_c_loop_gives_the_python_loops_bytes_with_jacobi_coupling(fmus):
    fmu_dir = next(iter(fmus.values())).parent
    scenario = load_scenario(ROOT / "scenarios" / "paper_step_faults.toml", ["simulation.stop=6"])
    python = _outcome(scenario, "ftc", fmu_dir, "python", "jacobi")
    assert _outcome(scenario, "ftc", fmu_dir, "c", "jacobi") == python
    # and Jacobi is another schedule: it must not give the Gauss-Seidel bytes
    assert _outcome(scenario, "ftc", fmu_dir, "c", "gauss-seidel")[3] != python[3]


def test_the_c_loop_reports_a_diverging_run_as_the_python_loop_does(fmus):
    """The fin locked at 0 deg from 6 s on limits_step_faults has no level trim (docs/BEYOND.md) and leaves
    the envelope: the same time, reason and partial rows from either loop, and rows stop at the divergence."""
    fmu_dir = next(iter(fmus.values())).parent
    lock = ["faults.fin.stuck.enabled=true", "faults.fin.stuck.hold=false", "faults.fin.stuck.angle=0.0",
            "faults.fin.stuck.onset=6.0", "simulation.stop=10"]
    scenario = load_scenario(ROOT / "scenarios" / "limits_step_faults.toml", lock)
    law = "ftc_active"
    c = _outcome(scenario, law, fmu_dir, "c")
    assert c[0].startswith("diverged") and c[1] < scenario.stop
    assert c == _outcome(scenario, law, fmu_dir, "python")
    # the envelope is left at the end of the step from t_k (its time is t_k + h): rows 0 .. k are kept
    rows = len(c[3]) // (8 * len(c[2]))
    assert rows == round(c[1] / scenario.step)


def test_two_c_loops_in_two_threads_give_the_sequential_bytes(fmus):
    """The C loop releases the interpreter lock; the FMUs take it for their Python: two co-simulations at once
    in two threads give what each gives alone."""
    fmu_dir = next(iter(fmus.values())).parent
    runs = {law: load_scenario(ROOT / "scenarios" / "paper_step_faults.toml", ["simulation.stop=2"])
            for law in ("ftc", "backstepping")}
    alone = {law: _outcome(s, law, fmu_dir, "c") for law, s in runs.items()}
    together = {}

    def run(law):
        together[law] = _outcome(runs[law], law, fmu_dir, "c")
    threads = [threading.Thread(target=run, args=(law,)) for law in runs]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert together == alone


# ---- the C loop alone, on fake FMI functions: its failure report -------------------------------------------
_SET = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                        ctypes.POINTER(ctypes.c_double))
_GET_BOOL = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                             ctypes.POINTER(ctypes.c_int))
_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


def _fake_instance(name, fail_at_time=None, fail_function=None):
    """An integrator x' = u as FMI functions (one input u, one output x, no feedthrough): x(t + h) = x + h u.
    ``fail_function`` returns fmi2Error (3) once t reaches ``fail_at_time``."""
    state = {"x": 0.0, "u": 0.0, "t": 0.0}

    def status(function):
        return 3 if function == fail_function and fail_at_time is not None and state["t"] >= fail_at_time else 0

    def set_real(c, vr, n, val):
        state["u"] = val[0]
        return status("fmi2SetReal")

    def get_real(c, vr, n, val):
        val[0] = state["x"]
        return status("fmi2GetReal")

    def do_step(c, t, h, last):
        state["t"] = t
        if status("fmi2DoStep"):
            return 3
        state["x"] += h * state["u"]
        return 0
    functions = {"fmi2SetReal": _SET(set_real), "fmi2GetReal": _SET(get_real),
                 "fmi2GetBoolean": _GET_BOOL(lambda c, vr, n, val: 0), "fmi2DoStep": _STEP(do_step)}
    one = lambda kind: (kind * 1)()  # noqa: E731
    return SimpleNamespace(name=name, dll=SimpleNamespace(**functions), STEP_FUNCTIONS=tuple(functions), c=None,
                           sampled=False, n_in=1, n_out=1,
                           n_bool=0, n_ff=0, in_vr=one(ctypes.c_uint), in_val=one(ctypes.c_double),
                           out_vr=one(ctypes.c_uint), out_val=one(ctypes.c_double), bool_vr=one(ctypes.c_uint),
                           bool_val=one(ctypes.c_int), rec_val=one(ctypes.c_double), rec_bool=one(ctypes.c_int),
                           sources=[])


def _chain(fail_at_time=None, fail_function=None):
    """a: x' = u with u = 1 (input never set: 0 -> set to 1 below); b: x' = a.x, Gauss-Seidel."""
    a = _fake_instance("a")
    b = _fake_instance("b", fail_at_time, fail_function)
    a.in_val[0] = 1.0
    b.sources = [(a.out_val, 0, 0)]
    return [a, b]


def test_the_c_loop_steps_by_hand_calculation():
    """h = 0.5 over 4 steps: a.x = 0.5 k; b (Gauss-Seidel, a's output after a's step) x_k+1 = x_k + 0.5 a.x_k+1:
    b.x = 0, 0.25, 0.75, 1.5, 2.5.  Rows record each at the start of its step; the last row, after the last."""
    order = _chain()
    s = stepper.CStepper(order, [i.sources for i in order], False, [0.0, 0.5, 1.0, 1.5, 2.0])
    assert s.run(0, 4) == 4
    s.final_row()
    assert s.rows.tolist() == [[0.0, 0.0], [0.5, 0.25], [1.0, 0.75], [1.5, 1.5], [2.0, 2.5]]
    # Jacobi: b steps on a's output of the previous point: x_k+1 = x_k + 0.5 * 0.5 k: 0, 0, 0.25, 0.75, 1.5
    order = _chain()
    s = stepper.CStepper(order, [i.sources for i in order], True, [0.0, 0.5, 1.0, 1.5, 2.0])
    assert s.run(0, 4) == 4
    s.final_row()
    assert [r[1] for r in s.rows.tolist()] == [0.0, 0.0, 0.25, 0.75, 1.5]


@pytest.mark.parametrize("function", ["fmi2DoStep", "fmi2SetReal", "fmi2GetReal"])
def test_the_c_loop_returns_at_the_first_failed_call_naming_component_function_and_step(function):
    order = _chain(fail_at_time=1.0, fail_function=function)
    s = stepper.CStepper(order, [i.sources for i in order], False, [0.0, 0.5, 1.0, 1.5, 2.0])
    done = s.run(0, 4)
    # b's calls of step k see the t of its last doStep: the doStep of t = 1.0 (step 2) fails itself; a set or a
    # get fails once that doStep has run, so in step 2 (get, after the step) or step 3 (set, before it)
    expected_step = {"fmi2DoStep": 2, "fmi2GetReal": 2, "fmi2SetReal": 3}[function]
    assert done == expected_step
    f = s.failure
    assert (f.component, s.failed_function(), f.status, f.step) == (1, function, 3, expected_step)


def test_no_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(stepper, "_LIBRARY", [])
    monkeypatch.setenv("SUPERCAV_COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("PATH", str(tmp_path))   # no gcc on it
    with pytest.raises(CosimError, match="gcc not found.*--master python"):
        stepper.compiled_stepper()
    assert not list((tmp_path / "cache").iterdir())   # nothing half-written left behind


def test_without_a_writable_home_the_loop_is_compiled_into_a_private_temporary_folder(monkeypatch, tmp_path):
    """A read-only home (here: a file where the cache folder would go, as root ignores permissions) must not
    stop the default master: the compiled loop goes to <tmp>/supercav-cosim-<uid>, made 0700."""
    import tempfile
    home = tmp_path / "home"
    home.write_text("not a folder")
    monkeypatch.setattr(stepper, "_LIBRARY", [])
    monkeypatch.delenv("SUPERCAV_COSIM_CACHE", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    lib = stepper.compiled_stepper()
    private = tmp_path / "tmp" / f"supercav-cosim-{os.getuid()}"
    assert Path(lib._name).parent == private and (private.stat().st_mode & 0o777) == 0o700
    # a folder there that others can write is not used
    monkeypatch.setattr(stepper, "_LIBRARY", [])
    private.chmod(0o777)
    with pytest.raises(CosimError, match="cannot write its compiled loop"):
        stepper.compiled_stepper()


def test_an_unknown_master_is_refused(fmus):
    from supercav_cosim.cosim.system import System
    with pytest.raises(CosimError, match="unknown master 'fortran'"):
        run_system(System([], []), 0.0, 1.0, 0.1, master="fortran")


# ---- Ctrl-C ------------------------------------------------------------------------------------------------
def _sigint_by_default():
    """The child's SIGINT at its default, whatever this process inherited: a shell that starts a job in the
    background (``cmd &``) ignores SIGINT in it and its children, and Python then keeps it ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("master", ["c", "python"])
def test_ctrl_c_stops_the_run_and_writes_nothing(fmus, tmp_path, master):
    """SIGINT while the loop steps (a progress line has been printed): exit 130 with 'interrupted', promptly,
    and no result folder.  Without holding the signal while the FMUs' Python runs, it surfaced as a failed
    fmi2DoStep (exit 1, 'co-simulation failed')."""
    fmu_dir = next(iter(fmus.values())).parent
    out = tmp_path / "results"
    proc = subprocess.Popen([sys.executable, "-m", "supercav_cosim.run", "paper_step_faults", "--out", str(out),
                             "--fmu-dir", str(fmu_dir), "--master", master, "--set", "simulation.stop=400",
                             "--set", 'simulation.laws=["ftc"]'],
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env=os.environ | {"PYTHONPATH": str(ROOT)}, preexec_fn=_sigint_by_default)
    try:
        for line in proc.stderr:
            if line.strip().startswith("t ="):   # the progress line: the loop is stepping
                break
        else:
            pytest.fail("no progress line")
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        rest = proc.stderr.read()
        rc = proc.wait(timeout=30)
        took = time.perf_counter() - sent
    finally:
        proc.kill()
    assert rc == 130, rest
    assert "interrupted" in rest and "co-simulation failed" not in rest
    assert not (out / "paper_step_faults").exists()
    print(f"{master}: stopped {took:.2f} s after SIGINT")
