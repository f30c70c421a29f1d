"""The planner's settings are declared once; everything that names them agrees with it."""

import argparse
from pathlib import Path

import pytest

from interval_planner.cli import _parser
from interval_planner.planner import PlannerConfig
from interval_planner.settings import (
    SETTINGS,
    add_cli_options,
    config_kwargs,
    markdown_table,
    schema_drift,
)
from msgs_json import MessageError, decode

README = Path(__file__).resolve().parents[1] / 'docs' / 'ground-station.md'


def test_readme_table_is_the_settings_table():
    assert markdown_table() in README.read_text()


def test_plan_request_schema_bounds_come_from_the_table():
    assert schema_drift() == []


@pytest.mark.parametrize(('tas_mps', 'ok'), [(25.0, False), (25.8, True), (396.0, True),
                                             (396.2, False)])
def test_schema_and_config_agree_on_tas(tas_mps, ok):
    """50 kt = 25.72 m/s and 770 kt = 396.12 m/s, by hand: the schema and PlannerConfig
    accept and refuse the same speeds."""
    doc = ('{"schema": "msgs_json/PlanRequest", "version": 1, "request_id": "r", '
           f'"origin_deg": [40, -10], "destination_deg": [42, -5], "tas_mps": {tas_mps}}}')
    if ok:
        decode(doc, 'msgs_json/PlanRequest')
        PlannerConfig(tas_mps=tas_mps)
    else:
        with pytest.raises(MessageError):
            decode(doc, 'msgs_json/PlanRequest')
        with pytest.raises(ValueError, match='expected 50 .. 770 kt'):
            PlannerConfig(tas_mps=tas_mps)


def test_cli_options_are_the_settings_in_edge_units():
    parser = argparse.ArgumentParser(allow_abbrev=False)
    add_cli_options(parser)
    args = parser.parse_args(['--tas-kt', '450', '--fanout', '7', '--dlat', '0.1',
                              '--ground-speed', 'triangle'])
    config = PlannerConfig(**config_kwargs(vars(args)))
    assert config.tas_mps == pytest.approx(450 * 1852 / 3600, rel=1e-15)
    assert (config.fanout, config.dlat_deg, config.ground_speed) == (7, 0.1, 'triangle')
    defaults = PlannerConfig(**config_kwargs(vars(parser.parse_args([]))))
    assert defaults == PlannerConfig()
    assert defaults.tas_mps == pytest.approx(400 * 1852 / 3600, rel=1e-15)
    for setting in SETTINGS:
        assert any(action.dest == setting.name for action in parser._actions)


def test_the_command_line_takes_no_abbreviations():
    with pytest.raises(SystemExit):
        _parser().parse_args(['plan', '--synthetic', '--tas', '236'])
