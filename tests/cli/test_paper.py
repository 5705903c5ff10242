"""`antiswing paper --out DIR`: results.json follows docs/formats.md §3 and the figures are written."""

import json

import pytest

from antiswing.cli import main


@pytest.mark.slow
def test_paper_command_writes_results_and_figures(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--grid", "25"]) == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    for key in ("config1", "config2"):
        entry = doc["damping_map"][key]
        assert {"max_damping", "k_del", "tau_del"} <= set(entry)
        assert 0.0 < entry["max_damping"] < 1.0
    rules = doc["fuzzy_rules"]
    assert len(rules) == 7 and all(len(row) == 7 for row in rules)
    assert rules[3][3] == "ZO"
    assert set(doc["maneuvers"]) == {"translate", "rotate", "combined"}
    for entry in doc["maneuvers"].values():
        assert {"controller", "residual_swing_deg", "settling_time_s", "final_error"} <= set(entry)
        assert entry["residual_swing_deg"] < 0.5
    for name in ("fig6_damping_map_delay.png", "fig8_damping_map_delay2.png",
                 "table1_fuzzy_rules.png", "maneuver_translate.png", "maneuver_rotate.png",
                 "maneuver_combined.png", "fuzzy_tuning.png"):
        assert (tmp_path / name).stat().st_size > 1000
    # the table in the layout of Table 1 goes to stdout
    assert "phi \\ phi_dot" in capsys.readouterr().out


def test_bad_grid_is_a_usage_error_naming_the_flag(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--grid", "2"]) == 2
    assert "--grid" in capsys.readouterr().err
