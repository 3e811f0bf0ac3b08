"""Plugin interface: entry points, an outside plugin, the CLI commands, the result contract."""

import json
import pathlib

import pytest
from fmu_drill_analyzers import AxialProblem, analyze, analyzers, make_manager

from fmu_drill.cli import main
from fmu_drill.errors import ParameterError
from fmu_drill.physics.axial import AxialParams

PLUGIN_DIR = pathlib.Path(__file__).parent / "plugins"
BUILTINS = {"shooting", "floquet", "dfm", "fdm"}


def test_builtins_are_loaded_from_entry_points():
    pm = make_manager()
    found = analyzers(pm)
    assert BUILTINS <= set(found)
    # each built-in came through the entry-point group, not a hard-coded import
    assert {found[n][1] for n in BUILTINS} == BUILTINS
    assert make_manager(entry_points=False).get_plugins() == set()


def test_outside_plugin_found_through_its_entry_point(tmp_path, monkeypatch):
    dist = tmp_path / "fmu_drill_example_plugin-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fmu-drill-example-plugin\n"
                                   "Version: 0.1.0\n")
    (dist / "entry_points.txt").write_text(
        "[fmu_drill.analyzers]\nsimulation_period = fmu_drill_example_plugin\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    pm = make_manager()
    found = analyzers(pm)
    assert found["simulation-period"][1] == "simulation_period"
    res = analyze("simulation-period", AxialProblem(AxialParams(4.5, 10, 1)), pm=pm, t_sim=120)
    assert res.converged
    shot = analyze("shooting", AxialProblem(AxialParams(4.5, 10, 1)), pm=pm)
    assert abs(res.period - shot.period) < 1e-8 * shot.period


def test_registered_plugin_and_duplicate_names(monkeypatch):
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    import fmu_drill_example_plugin as plug

    pm = make_manager([plug])
    assert "simulation-period" in analyzers(pm)

    class Clash:
        from fmu_drill_analyzers import AnalyzerInfo, hookimpl

        @staticmethod
        @hookimpl
        def fmu_drill_analyzers():
            from fmu_drill_analyzers import AnalyzerInfo

            return [AnalyzerInfo("shooting", "a second shooting")]

    pm.register(Clash())
    with pytest.raises(RuntimeError, match="provided twice"):
        analyzers(pm)


def test_unknown_analyzer_is_a_parameter_error():
    with pytest.raises(ParameterError, match="analyzer"):
        analyze("nope", AxialProblem(AxialParams(4.5, 10, 1)))


def test_plugins_command_lists_one_line_each(capsys):
    assert main(["plugins"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    names = {ln.split()[0] for ln in lines}
    assert BUILTINS <= names


def test_analyze_json_has_the_contract_keys(capsys):
    assert main(["analyze", "shooting", "--tau", "4.5", "--lambda", "10", "--v0", "1",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("analyzer", "converged", "period", "multipliers", "w1_min", "w1_max",
                "w2_min", "w2_max", "diagnostics"):
        assert key in d
    assert d["converged"] is True
    assert all(len(z) == 2 for z in d["multipliers"])
    assert d["diagnostics"]["iterations"] >= 1


def test_failure_is_a_result_not_a_traceback(capsys):
    # beyond the threshold (lambda = 10, v0 = 1: between 10.5 and 11) cycles grow unbounded
    assert main(["analyze", "shooting", "--tau", "12", "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["converged"] is False and "bounded" in d["reason"]


def test_bad_input_exits_2_with_one_line(capsys):
    assert main(["analyze", "shooting", "--tau", "-1"]) == 2
    err = capsys.readouterr().err
    assert "tau" in err and len(err.strip().splitlines()) == 1
    assert main(["analyze", "fdm", "--method", "filippov"]) == 2
