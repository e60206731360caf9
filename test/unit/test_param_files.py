"""Parameter files as fleets keep them, read by the offline tools (``replay``/``canlog``/``fig2``
``--params``): other nodes' keys in a section for every node (``/**:``) are ignored with one
warning naming them; an unknown key in the node's own section stays an error (typo protection).

The node reads the same files through rcl: test/dds/test_node_param_files.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from skid_monitor.errors import ParameterError, UserError
from skid_monitor.io import param_files as pf

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "skid_monitor" / "data" / "sample_drive.yaml"

# A vehicle_info file of a fleet: keys of other nodes for every node, the monitor's own section beside.
FLEET = """\
/**:
  ros__parameters:
    wheel_radius: 0.35
    vehicle_name: car1
    use_sim_time: false
/**/skid_monitor:
  ros__parameters:
    phi: 0.4
    vehicle:
      mass: 1234.0
"""


def write(tmp_path: Path, text: str, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_other_nodes_keys_under_the_any_node_section_are_ignored_with_one_warning(tmp_path):
    path = write(tmp_path, FLEET, "fleet_a.yaml")
    said: list[str] = []
    overrides = pf.read_params_file(path, warn=said.append)
    assert overrides == {"phi": 0.4, "vehicle.mass": 1234.0}
    assert said == [f"{path}: ignored vehicle_name, wheel_radius under '/**': not parameters of skid_monitor "
                    "(other nodes' keys in a section for every node)"]
    assert pf.read_params_file(path, warn=said.append) == overrides and len(said) == 1  # once per file


def test_replay_with_a_fleet_file_warns_once_on_stderr_and_uses_the_own_section(tmp_path, capsys):
    from skid_monitor.cli import main

    path = write(tmp_path, FLEET.replace("phi: 0.4", "phi: 0.55"), "fleet_b.yaml")
    rc = main(["replay", str(REPO / "skid_monitor" / "data" / "sample_drive.mcap"), "--params", str(path),
               "--out", str(tmp_path / "out"), "--no-plot"])
    err = capsys.readouterr().err
    assert rc == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert warnings == [f"warning: {path}: ignored vehicle_name, wheel_radius under '/**': not parameters of "
                        "skid_monitor (other nodes' keys in a section for every node)"]


@pytest.mark.parametrize("section", ["skid_monitor", "/skid_monitor", "/**/skid_monitor", "/car1/skid_monitor",
                                     "car1/skid_monitor"])
def test_an_unknown_key_in_the_node_s_own_section_is_refused(tmp_path, section):
    path = write(tmp_path, f"{section}:\n  ros__parameters:\n    wheel_radius: 0.3\n")
    with pytest.raises(ParameterError) as err:
        pf.load_params_file(path)
    assert str(err.value) == f"{path}: unknown parameter 'wheel_radius'"


def test_a_key_both_in_the_own_section_and_under_any_node_is_refused(tmp_path):
    path = write(tmp_path, FLEET + "    wheel_radius: 0.35\n")
    with pytest.raises(ParameterError, match="unknown parameter 'wheel_radius'"):
        pf.load_params_file(path)


def test_a_bad_value_of_a_known_key_under_any_node_is_refused(tmp_path):
    """Under /** our own names still apply (rcl gives them to the node): their values are checked."""
    path = write(tmp_path, "/**:\n  ros__parameters:\n    phi: -1.0\n    vehicle_name: car1\n")
    with pytest.raises(ParameterError, match="phi: must be > 0"):
        pf.load_params_file(path)


@pytest.mark.parametrize(("text", "phi"), [
    ("/*:\n  ros__parameters:\n    phi: 0.31\n", 0.31),
    ("/car1/*:\n  ros__parameters:\n    phi: 0.32\n", 0.32),
    ("car1:\n  skid_monitor:\n    ros__parameters:\n      phi: 0.33\n", 0.33),  # rcl's nested namespace
    ("other_node:\n  ros__parameters:\n    x: 1\n/**/skid_monitor:\n  ros__parameters:\n    phi: 0.34\n", 0.34),
])
def test_the_sections_that_apply_in_some_namespace_are_read(tmp_path, text, phi):
    assert pf.load_params_file(write(tmp_path, text))["phi"] == phi


def test_a_file_for_other_nodes_only_is_one_error(tmp_path):
    path = write(tmp_path, "vehicle_info:\n  ros__parameters:\n    wheel_radius: 0.3\n")
    with pytest.raises(UserError) as err:
        pf.load_params_file(path)
    assert str(err.value) == f"{path}: no entry for node 'skid_monitor' or '/**'"


@pytest.mark.parametrize(("pattern", "fqn", "applies"), [
    ("/**", "/skid_monitor", True), ("/**", "/a/b/skid_monitor", True),
    ("/**/skid_monitor", "/skid_monitor", True), ("/**/skid_monitor", "/a/b/skid_monitor", True),
    ("skid_monitor", "/skid_monitor", True), ("skid_monitor", "/car1/skid_monitor", False),
    ("car1/skid_monitor", "/car1/skid_monitor", True), ("/*/skid_monitor", "/skid_monitor", False),
    ("/*", "/skid_monitor", True), ("/*", "/car1/skid_monitor", False), ("/car1/*", "/car1/skid_monitor", True),
    ("/**/other", "/car1/skid_monitor", False),
])
def test_section_names_match_as_rcl_matches_them(pattern, fqn, applies):
    """The table rcl's own matching gives (test/dds/test_node_param_files.py checks it against rclpy)."""
    assert pf.Section(pattern, {}).matches(fqn) is applies


def test_the_sample_parameter_files_apply_under_any_namespace_and_refuse_typos():
    for path in (SAMPLE, REPO / "config" / "skid_monitor.yaml"):
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
        (key,) = doc
        section = pf.Section(key, {})
        assert section.matches("/skid_monitor") and section.matches("/car1/skid_monitor"), (path, key)
        assert section.names_node("skid_monitor"), f"{path}: {key!r} would only warn about a typo"
