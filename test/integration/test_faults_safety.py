"""Safety of inputs: no code execution from data, user paths opened as given, no CAN transmission.

- The package source (AST, not text) has no pickle/marshal/shelve, no eval/exec/compile, no
  ``yaml.load`` without a safe loader (nor unsafe_load/full_load), no ``shell=True``, no os.system.
- Files named by the user (parameter file, signal map, DBC, CAN log, bag) are opened at the path as
  given: no glob, no $VAR expansion, relative to the working directory.
- The node only listens on CAN: nothing outside the test/demo helper ``can/encode.py`` calls
  ``send``/``send_periodic``, and the live input's bus is the read-only wrapper that refuses both.
"""

from __future__ import annotations

import ast
import uuid
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "skid_monitor"
SOURCES = sorted(PKG.rglob("*.py"))
BANNED_MODULES = {"pickle", "cPickle", "marshal", "shelve", "dill", "cloudpickle", "joblib"}
BANNED_CALLS = {"eval", "exec", "compile", "__import__"}
SAFE_LOADERS = {"SafeLoader", "CSafeLoader", "BaseLoader",
                "_RosYamlLoader"}  # params.py: a SafeLoader with one more float form (checked below)


def test_the_projects_own_yaml_loader_is_a_safe_loader():
    import yaml

    from skid_monitor.io.param_files import _RosYamlLoader

    assert issubclass(_RosYamlLoader, yaml.SafeLoader)
    assert _RosYamlLoader.yaml_constructors == yaml.SafeLoader.yaml_constructors  # no constructor added
    with pytest.raises(yaml.YAMLError):
        yaml.load("!!python/object/apply:os.system ['true']", Loader=_RosYamlLoader)
TRANSMIT_OK = {PKG / "can" / "encode.py"}  # feed_bus: sends test/demo frames on a virtual bus


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield node


def _name(func: ast.expr) -> str:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return f"{_name(func.value)}.{func.attr}"
    return ""


def test_sources_found():
    assert len(SOURCES) > 20 and PKG / "core" / "samples.py" in SOURCES


@pytest.mark.parametrize("path", SOURCES, ids=[str(p.relative_to(PKG)) for p in SOURCES])
def test_no_code_execution_from_data(path):
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    problems = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            problems += [f"import {a.name}" for a in node.names if a.name.split(".")[0] in BANNED_MODULES]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in BANNED_MODULES:
            problems.append(f"from {node.module} import")
    for call in _calls(tree):
        name = _name(call.func)
        line = f"{path.name}:{call.lineno}"
        # __import__("can") with a constant module name (live.py) is a lazy import, not data
        lazy_import = name == "__import__" and call.args and isinstance(call.args[0], ast.Constant)
        if name in BANNED_CALLS and not lazy_import:
            problems.append(f"{line} {name}()")
        if name.endswith(("yaml.unsafe_load", "yaml.full_load", "yaml.unsafe_load_all", "yaml.full_load_all")):
            problems.append(f"{line} {name}()")
        if name.endswith(("yaml.load", "yaml.load_all")):
            loader = [k.value for k in call.keywords if k.arg == "Loader"] + call.args[1:2]
            if not loader or _name(loader[0]).split(".")[-1] not in SAFE_LOADERS:
                problems.append(f"{line} {name}() without SafeLoader")
        if name in ("os.system", "os.popen") or name.startswith("os.exec"):
            problems.append(f"{line} {name}()")
        if any(k.arg == "shell" and not (isinstance(k.value, ast.Constant) and k.value.value is False)
               for k in call.keywords):
            problems.append(f"{line} {name}(shell=...)")
    assert not problems, problems


def test_nothing_transmits_on_can_outside_the_test_helper():
    senders = []
    for path in SOURCES:
        if path in TRANSMIT_OK or path == PKG / "can" / "live.py":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for call in _calls(tree):
            name = _name(call.func)
            if name.endswith((".send", ".send_periodic")) or name in ("feed_bus",) or name.endswith(".feed_bus"):
                senders.append(f"{path.relative_to(PKG)}:{call.lineno} {name}")
    assert not senders, senders
    live = (PKG / "can" / "live.py")
    if live.exists():  # live.py may define send() on its wrapper, but never call one
        calls = [_name(c.func) for c in _calls(ast.parse(live.read_text(encoding="utf-8")))]
        assert not [c for c in calls if c.endswith((".send", ".send_periodic"))], calls


def test_live_can_input_bus_refuses_to_transmit():
    import can

    from skid_monitor.can import live
    from skid_monitor.can.config import profile_overlay
    from skid_monitor.core.params import validate

    ch = f"skid_safety_{uuid.uuid4().hex}"
    params = validate({**profile_overlay("bmw_e9x"), "can.interface": "virtual", "can.channel": ch,
                       "can.profile": "bmw_e9x"})
    inp = live.CanInput(params, lambda s: None)
    spy = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    inp.start()
    try:
        import time

        end = time.monotonic() + 5
        while inp._bus is None and time.monotonic() < end:
            time.sleep(0.01)
        bus = inp._bus
        assert isinstance(bus, live.ReadOnlyBus)
        for attempt in (lambda: bus.send(can.Message(arbitration_id=0x7DF, data=b"\x02\x01\x00")),
                        lambda: bus.send_periodic(can.Message(arbitration_id=0x7DF), 0.1)):
            with pytest.raises(live.SendRefusedError):
                attempt()
        assert spy.recv(0.2) is None  # nothing reached the bus
    finally:
        inp.stop()
        spy.shutdown()


# ----------------------------------------------------------------------------------- user paths
ODD_NAMES = ["$HOME", "*", "~x", "a b", "ünï", "[ab]", "%s"]


@pytest.mark.parametrize("odd", ODD_NAMES)
def test_parameter_file_opened_as_given(odd, tmp_path, monkeypatch):
    from skid_monitor.errors import UserError
    from skid_monitor.io.param_files import load_params_file

    monkeypatch.chdir(tmp_path)
    d = tmp_path / odd
    d.mkdir()
    (d / f"{odd}.yaml").write_text("/**:\n  ros__parameters:\n    phi: 0.31\n", encoding="utf-8")
    rel = f"{odd}/{odd}.yaml"
    assert load_params_file(rel)["phi"] == 0.31  # relative to the working directory, literally
    with pytest.raises(UserError) as exc:
        load_params_file(f"{odd}/other.yaml")
    assert f"{odd}/other.yaml" in str(exc.value)  # the path as the user wrote it


@pytest.mark.parametrize("odd", ["$HOME", "*", "a b", "[ab]"])
def test_signal_map_and_logs_opened_as_given(odd, tmp_path, monkeypatch):
    from skid_monitor.can.logs import check_log
    from skid_monitor.can.signal_map import load_signal_map
    from skid_monitor.errors import UserError

    monkeypatch.chdir(tmp_path)
    (tmp_path / f"{odd}.yaml").write_text("signals:\n  - {message: 0x1A0, signal: S, input: yaw_rate}\n",
                                          encoding="utf-8")
    assert load_signal_map(f"{odd}.yaml").entries[0].input == "yaw_rate"
    (tmp_path / f"{odd}.log").write_text("(1.0) can0 1A0#00\n", encoding="ascii")
    assert check_log(f"{odd}.log") == Path(f"{odd}.log")
    with pytest.raises(UserError, match="not found"):
        check_log(f"{odd}x.log")  # no glob: '*x.log' would match nothing else either way
    (tmp_path / "decoy.log").write_text("(1.0) can0 1A0#00\n", encoding="ascii")
    if odd == "*":
        with pytest.raises(UserError, match="not found"):
            check_log("*.logx")


def test_bag_path_opened_as_given(tmp_path, monkeypatch):
    from skid_monitor.bag.reader import BagInput
    from skid_monitor.core.params import validate
    from skid_monitor.errors import UserError

    monkeypatch.chdir(tmp_path)
    (tmp_path / "real.bag").write_bytes(b"")
    with pytest.raises(UserError) as exc, BagInput("*.bag", validate({})):
        pass
    assert "*.bag" in str(exc.value) and "not found" in str(exc.value)
