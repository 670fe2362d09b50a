"""The report writes the paper's figures and a claims table whose numbers come from the runs."""
import re
import subprocess
import sys

from paths import ROOT


def test_report_writes_figures_and_claims(tmp_path):
    r = subprocess.run([sys.executable, "-m", "supercav_cosim.report", "--out", str(tmp_path), "--engine",
                        "monolithic"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) == 12 and pngs[0].startswith("fig05_06") and pngs[-1].startswith("fig24")
    assert all((tmp_path / p).stat().st_size > 10_000 for p in pngs)
    text = (tmp_path / "REPRODUCTION.md").read_text()
    rows = [line for line in text.splitlines() if re.match(r"\| [0-9]", line)]
    assert len(rows) >= 9
    assert all(line.rstrip().endswith(("reproduced |", "x the claim) |", "later) |", "partly |")) for line in rows)
    # the FTC-versus-backstepping claim is supported by the project's numbers (tests/test_monolithic.py)
    assert any("tracks better" in line and line.rstrip().endswith("| reproduced |") for line in rows)
    for png in pngs:
        assert f"]({png})" in text


def test_a_template_needs_every_value_and_a_placeholder_for_each():
    """supercav_cosim/templates: a report that silently drops a table, or shows ``${x}``, is refused."""
    import pytest

    from supercav_cosim.reports.templates import render_lines, render_template
    values = {"key": "plant.sigma", "fixed": "", "metric": "iae.z", "header": "| k | ftc |", "separator": "|---|---|",
              "rows": "| 0.03 | o 0.1 |"}
    lines = render_lines("campaign_sweep.md", values)
    assert lines[0] == "" and lines[1].startswith("Sweep of `plant.sigma` (the rest as the base scenario)")
    assert lines[-1] == "| 0.03 | o 0.1 |"
    with pytest.raises(KeyError, match=r"no value for \['rows'\]"):
        render_template("campaign_sweep.md", {k: v for k, v in values.items() if k != "rows"})
    with pytest.raises(KeyError, match=r"no placeholder for \['extra'\]"):
        render_template("campaign_sweep.md", {**values, "extra": "x"})
