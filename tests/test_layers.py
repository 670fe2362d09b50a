"""The package's layers, read from the source's imports (ast, imports inside functions included):
no import cycle; model/ on the standard library alone; fmi/ on model/; cosim/ on neither model/ nor the
application; the FMU runtime (model/ and fmi/slave.py) on the standard library and pythonfmu alone."""
import ast
import re
import sys
from pathlib import Path

import pytest
from paths import ROOT

PACKAGE = ROOT / "supercav_cosim"
NAME = "supercav_cosim"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(name: str) -> set[str]:
    """Every module ``name`` imports: absolute names; a project module resolved to the module itself."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            # "from . import metrics" imports a module; "from .x import name" imports x
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in MODULES]
            found |= set(subs) if subs else {target}
    return found


def _project_imports(name: str) -> set[str]:
    out = set()
    for imp in _imports(name):
        if imp == NAME or imp.startswith(NAME + "."):
            while imp not in MODULES:  # "supercav_cosim.model.blocks.Block" -> its module
                imp = imp.rpartition(".")[0]
            out.add(imp)
    return out - {name}


def _layer(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ("model", "fmi", "cosim") else "application"


def test_the_analysis_sees_imports_inside_functions():
    # a self-check of the reader: result_files.py imports metrics at module level, and the reader resolves it;
    # run.py imports a plotting module inside a function
    assert "supercav_cosim.analysis.metrics" in _project_imports("supercav_cosim.runs.result_files")
    assert "supercav_cosim.model.blocks.block" in _project_imports("supercav_cosim.fmi.slave")
    assert "supercav_cosim.reports.figures" in _project_imports("supercav_cosim.run")


def test_no_import_cycle():
    graph = {m: _project_imports(m) for m in MODULES}
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                pytest.fail("import cycle: " + " -> ".join(path[path.index(n):] + [n]))
            if n not in state:
                visit(n)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


@pytest.mark.parametrize("name", [m for m in MODULES if _layer(m) == "model"])
def test_model_imports_only_the_standard_library_and_itself(name):
    for imp in _imports(name):
        top = imp.split(".")[0]
        if top == NAME:
            assert _layer(imp) == "model", f"{name} imports {imp}"
        else:
            assert top in sys.stdlib_module_names or top == "__future__", f"{name} imports {imp}"


@pytest.mark.parametrize("name", [m for m in MODULES if _layer(m) == "cosim"])
def test_cosim_knows_no_model_and_no_application(name):
    for imp in _project_imports(name):
        assert _layer(imp) == "cosim", f"{name} imports {imp}"


@pytest.mark.parametrize("name", [m for m in MODULES if _layer(m) == "fmi"])
def test_fmi_depends_only_on_model(name):
    for imp in _project_imports(name):
        assert _layer(imp) in ("fmi", "model") or imp == NAME, f"{name} imports {imp}"


def test_the_fmu_runtime_needs_only_the_standard_library_and_pythonfmu():
    from supercav_cosim.fmi.packaging import vendored_files
    for path, _ in vendored_files():
        name = _module_name(path)
        for imp in _imports(name):
            top = imp.split(".")[0]
            assert (top in sys.stdlib_module_names or top in ("__future__", "pythonfmu")
                    or (top == NAME and _layer(imp) in ("model", "fmi"))), f"{name} imports {imp}"


def test_the_tests_take_the_repository_root_from_one_place():
    """tests/paths.py defines ROOT; no other test module works it out again (issue 23)."""
    computed = "__file__" + ").resolve().parents"   # built here, so that this file does not hold it
    again = [p.name for p in sorted((ROOT / "tests").rglob("*.py"))
             if p.name != "paths.py" and computed in p.read_text(encoding="utf-8")]
    assert again == []


#: the longest a function of the package may run, docstring not counted (issue 23)
MAX_FUNCTION_LINES = 60


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines from the first statement after the docstring to the function's last line."""
    body = node.body
    if len(body) > 1 and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:]
    return node.end_lineno - body[0].lineno + 1


def test_the_line_count_leaves_out_the_docstring_only():
    source = 'def f():\n    """One\n    two."""\n    a = 1\n\n    return a\n'
    assert _body_lines(ast.parse(source).body[0]) == 3          # a = 1, the blank line, return a
    assert _body_lines(ast.parse("def g(): pass").body[0]) == 1


def test_no_function_in_the_package_runs_past_60_lines():
    long = [f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({_body_lines(node)} lines)"
            for path in MODULES.values() for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _body_lines(node) > MAX_FUNCTION_LINES]
    assert long == []


# ---------------------------------------------------------------------------------------------
# The rooms (issue 31): commands at the root, the application in rooms that depend one way, one name per module
# ---------------------------------------------------------------------------------------------
#: the application's rooms, each depending only on those before it (and on model/, fmi/, cosim/)
ROOMS = ("loop", "analysis", "runs", "campaigns", "reports")
#: the command modules at the package root (each is ``python -m supercav_cosim.<command>``), and the rest of it
COMMANDS = ("build", "run", "campaign", "report", "tuning", "beyond", "trim", "score")
ROOT_MODULES = {"supercav_cosim", "supercav_cosim.cli", *(f"supercav_cosim.{c}" for c in COMMANDS)}


def _room(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 2 and parts[1] in ROOMS else None


def test_the_package_root_holds_the_commands_and_the_console_script_only():
    at_root = {m for m, p in MODULES.items() if p.parent == PACKAGE}
    assert at_root == ROOT_MODULES
    for command in COMMANDS:   # thin: a main, and no library function another module imports
        assert "def main(" in MODULES[f"supercav_cosim.{command}"].read_text(encoding="utf-8"), command


def test_no_module_but_the_console_script_imports_a_command():
    commands = {f"supercav_cosim.{c}" for c in COMMANDS}
    importers = {m: _project_imports(m) & commands for m in MODULES if m != "supercav_cosim.cli"}
    assert {m: sorted(i) for m, i in importers.items() if i} == {}


@pytest.mark.parametrize("room", ROOMS)
def test_each_room_of_the_application_depends_only_on_those_before_it(room):
    allowed = set(ROOMS[:ROOMS.index(room) + 1])
    for name in (m for m in MODULES if _room(m) == room):
        for imp in _project_imports(name):
            other = _room(imp)
            assert other is None or other in allowed, f"{name} imports {imp}"
            assert imp not in ROOT_MODULES - {"supercav_cosim"}, f"{name} imports the command {imp}"


def test_no_two_modules_share_a_file_name():
    files = [p for p in PACKAGE.rglob("*") if p.suffix in (".py", ".c", ".h") and p.name != "__init__.py"
             and "__pycache__" not in p.parts]
    names = [p.name for p in files]
    assert sorted({n for n in names if names.count(n) > 1}) == []


#: the longest a Python module of the package may be, and a C file (issue 31: "about 400" and "about 700")
MAX_MODULE_LINES, MAX_C_LINES = 400, 700


def test_no_module_is_longer_than_400_lines_nor_a_c_file_than_700():
    long = [f"{p.relative_to(ROOT)} ({n} lines)" for p in sorted(PACKAGE.rglob("*"))
            if p.suffix in (".py", ".c", ".h") and "__pycache__" not in p.parts
            and (n := len(p.read_text(encoding="utf-8").splitlines())) > (MAX_C_LINES if p.suffix != ".py"
                                                                           else MAX_MODULE_LINES)]
    assert long == []


def _layout_rows() -> dict[str, str]:
    """The README's Layout table: folder (its first cell, backticked) -> the row's text."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("\n## Layout"):]
    section = section[:section.index("\n## ", 1)]
    rows = {}
    for line in section.splitlines():
        cells = line.split("|")
        if len(cells) > 2 and cells[1].strip().startswith("`supercav_cosim"):
            rows[cells[1].strip().strip("`")] = "|".join(cells[2:])
    return rows


def test_the_readme_layout_names_every_module_in_its_folders_row():
    rows = _layout_rows()
    missing = []
    for path in sorted(PACKAGE.rglob("*")):
        if path.suffix not in (".py", ".c", ".h") or path.name == "__init__.py" or "__pycache__" in path.parts:
            continue
        folder = path.parent.relative_to(ROOT).as_posix() + "/"
        if f"`{path.name}`" not in rows.get(folder, ""):
            missing.append(path.relative_to(ROOT).as_posix())
    assert missing == []
    # and no row names a module that is not there
    for folder, row in rows.items():
        for name in re.findall(r"`([\w.]+\.(?:py|c|h))`", row):
            assert (ROOT / folder / name).is_file(), f"{folder}{name}"


#: where a law's name may be compared: its own file, the registry, the declarations; nowhere in the loop, the
#: engines, the blocks or the FMI layers (the controller holds a law object: docs/EXTENDING.md, "Adding a law")
DISPATCH_FREE = ("supercav_cosim.model.blocks", "supercav_cosim.loop", "supercav_cosim.runs", "supercav_cosim.cosim",
                 "supercav_cosim.fmi", "supercav_cosim.campaigns")


def test_no_module_of_the_loop_the_engines_or_the_blocks_compares_a_law_name():
    from supercav_cosim.model.parameters import LAWS
    found = []
    for name, path in MODULES.items():
        if not name.startswith(DISPATCH_FREE):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Compare):
                for side in [node.left, *node.comparators]:
                    values = side.elts if isinstance(side, (ast.Tuple, ast.List, ast.Set)) else [side]
                    if any(isinstance(v, ast.Constant) and v.value in LAWS for v in values):
                        found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert found == []
