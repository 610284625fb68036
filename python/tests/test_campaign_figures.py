"""``python -m fov figures SUMMARY.json --out FIG.png``: a campaign's preservation rate per grid
cell, one panel per level of a case factor; clear errors for summaries it cannot draw."""

import json
import subprocess
import sys

import pytest

import fov
from fov.figures import campaign_figure, default_panel, load_summary

# 2 variants (cases) x 2 fault families (cases) x 2 leader speeds (levels), short runs.
CASES = """
name = "py-cases"
base = "paper"
t_final_s = 2.0
runs = 2
seed = 4

[[grid]]
name = "variant"
cases = [
  { label = "no observer", remove = ["observer"] },
  { label = "observer f = 2", set = { "observer" = { gains = "fixed", f = 2.0 } } },
]

[[grid]]
name = "fault"
cases = [
  { label = "sine 0.2 Hz", set = { "faults[1].frequency_hz" = 0.2 } },
  { label = "fault-free", remove = ["faults"] },
]

[[grid]]
path = "leaders[0].speed_mps"
levels = [0.1, 100.0]
"""

PNG = b"\x89PNG\r\n\x1a\n"


def figures(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "fov", "figures", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def summary_path(tmp_path_factory: pytest.TempPathFactory) -> str:
    res = fov.campaign(CASES, threads=2)
    path = tmp_path_factory.mktemp("campaign") / "summary.json"
    path.write_text(json.dumps(res.summary))
    return str(path)


def test_a_case_campaign_has_labelled_columns_and_cells():
    res = fov.campaign(CASES, threads=1)
    assert list(res.table)[2:5] == ["variant", "fault", "leaders[0].speed_mps"]
    assert list(res.table["variant"][:8]) == ["no observer"] * 4 + ["observer f = 2"] * 4
    cells = res.summary["by_cell"]
    assert len(cells) == 8
    assert cells[5]["levels"] == {"variant": "observer f = 2", "fault": "sine 0.2 Hz", "leaders[0].speed_mps": 100.0}
    # The runaway leader loses an edge in every run; the others keep them all.
    for c in cells:
        fast = c["levels"]["leaders[0].speed_mps"] == 100.0
        assert c["preserved_rate"] == (0.0 if fast else 1.0)
        assert c["lost"] == (2 if fast else 0)
        assert (c["first_loss_t_s_median"] is None) == (not fast)
    with pytest.raises(fov.FovError, match=r'grid\[0\]\.cases\[1\]\.label'):
        fov.campaign(CASES.replace('"observer f = 2"', '"no observer"'))


def test_the_heat_map_is_written(summary_path, tmp_path):
    out = tmp_path / "figs" / "rates.png"
    r = figures(summary_path, "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(out)
    data = out.read_bytes()
    assert data.startswith(PNG) and len(data) > 1000


def test_axes_and_panels_can_be_chosen(summary_path, tmp_path):
    out = tmp_path / "by-fault.png"
    r = figures(summary_path, "--out", str(out), "--panel", "fault", "--x", "leaders[0].speed_mps", "--y", "variant")
    assert r.returncode == 0, r.stderr
    assert out.read_bytes().startswith(PNG)


def test_one_other_factor_gives_bars_and_none_gives_one_bar_per_panel_level(summary_path, tmp_path):
    s = load_summary(summary_path)
    # Keep the cells of one leader speed and drop that factor: variant x fault only.
    one = dict(s)
    one["by_factor"] = {k: v for k, v in s["by_factor"].items() if k != "leaders[0].speed_mps"}
    one["by_cell"] = [
        {**c, "levels": {k: v for k, v in c["levels"].items() if k != "leaders[0].speed_mps"}}
        for c in s["by_cell"]
        if c["levels"]["leaders[0].speed_mps"] == 0.1
    ]
    p = campaign_figure(one, tmp_path / "bars.png")
    assert open(p, "rb").read().startswith(PNG)
    only = dict(one)
    only["by_factor"] = {"variant": s["by_factor"]["variant"]}
    only["by_cell"] = [
        {**c, "levels": {"variant": c["levels"]["variant"]}} for c in one["by_cell"] if c["levels"]["fault"] == "fault-free"
    ]
    p = campaign_figure(only, tmp_path / "single.png")
    assert open(p, "rb").read().startswith(PNG)


def test_the_default_panel_is_the_factor_with_the_most_levels_whatever_its_name(summary_path, tmp_path):
    assert default_panel({"a": [1, 2], "b": [1, 2, 3], "c": [1, 2, 3]}) == "b"  # first on a tie
    assert default_panel({"a": [1, 2], "b": [1, 2, 3]}, x="b") == "a"
    with pytest.raises(fov.FovError, match=r"--panel: no grid factor is left"):
        default_panel({"a": [1]}, x="a")
    s = load_summary(summary_path)
    s["by_factor"] = {("family" if k == "variant" else k): v for k, v in s["by_factor"].items()}
    s["by_cell"] = [{**c, "levels": {("family" if k == "variant" else k): v for k, v in c["levels"].items()}} for c in s["by_cell"]]
    renamed = tmp_path / "no-variant.json"
    renamed.write_text(json.dumps(s))
    out = tmp_path / "x.png"
    r = figures(str(renamed), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert out.read_bytes().startswith(PNG)


def test_a_summary_without_a_named_factor_is_refused_by_name(summary_path, tmp_path):
    out = tmp_path / "x.png"
    r = figures(summary_path, "--out", str(out), "--panel", "nope")
    assert r.returncode == 1 and "`nope`" in r.stderr and "`variant`" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
    r = figures(summary_path, "--out", str(out), "--x", "nope")
    assert r.returncode == 1 and "`nope`" in r.stderr and "Traceback" not in r.stderr
    r = figures(summary_path, "--out", str(out), "--panel", "variant", "--x", "variant")
    assert r.returncode == 1 and "panel factor" in r.stderr
    # Three factors besides the panel factor do not fit one heat map.
    s = load_summary(summary_path)
    s["by_factor"]["extra"] = [{"level": 1}]
    many = tmp_path / "many.json"
    many.write_text(json.dumps(s))
    r = figures(str(many), "--out", str(out))
    assert r.returncode == 1 and "at most two factors" in r.stderr and "`extra`" in r.stderr
    # Not a summary, or no file at all.
    notsum = tmp_path / "other.json"
    notsum.write_text("{}")
    r = figures(str(notsum), "--out", str(out))
    assert r.returncode == 1 and "not a campaign summary" in r.stderr
    r = figures(str(tmp_path / "missing.json"), "--out", str(out))
    assert r.returncode == 1 and "missing.json" in r.stderr and "Traceback" not in r.stderr
    # The campaign flags are refused for a scenario.
    r = figures("paper-nominal", "--out", str(tmp_path / "d"), "--panel", "variant")
    assert r.returncode == 1 and "--panel" in r.stderr
