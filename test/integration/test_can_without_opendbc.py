"""The CAN profiles where the opendbc package is not installed (it is on PyPI only, so rosdep
cannot install it: setup.py's extra ``opendbc``). The command says in one line which pip package
to install or to give the DBC file; no traceback.

Each case runs in a fresh interpreter whose import system cannot find opendbc (a meta-path
finder that refuses it, as when it is not installed), the rest of the package unchanged.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

BLOCK_OPENDBC = """
import importlib.abc, sys
class _NoOpendbc(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "opendbc" or name.startswith("opendbc."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _NoOpendbc())
sys.modules.pop("opendbc", None)
"""


def _run(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", BLOCK_OPENDBC + code], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def test_the_blocker_makes_opendbc_missing(tmp_path):
    done = _run("import opendbc", tmp_path)
    assert done.returncode == 1 and "ModuleNotFoundError: No module named 'opendbc'" in done.stderr


def test_canlog_with_a_profile_says_which_pip_package_or_dbc_file(tmp_path):
    log = tmp_path / "drive.log"
    log.write_text("(1.000000) can0 0AA#0000000000000000\n")
    done = _run(f"from skid_monitor.cli import main; sys.exit(main(['canlog', {str(log)!r}, '--profile', 'toyota', "
                f"'--out', {str(tmp_path / 'out')!r}]))", tmp_path)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "skid-monitor canlog: error: --profile toyota needs the opendbc package, which is not installed: "
        "pip install opendbc (setup.py's extra 'opendbc'), or give the DBC file: --dbc FILE with --signals "
        "MAP.yaml instead of --profile"]


def test_the_node_parameters_name_can_dbc_instead(tmp_path):
    """The node's CAN setup (can.profile) names its own parameters as the alternative."""
    done = _run("from skid_monitor.can.config import setup_from_params\n"
                "from skid_monitor.core.params import defaults\n"
                "from skid_monitor.errors import UserError\n"
                "try:\n    setup_from_params({**defaults(), 'can.profile': 'bmw_e9x'})\n"
                "except UserError as e:\n    print(e)\n", tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == (
        "can.profile bmw_e9x needs the opendbc package, which is not installed: pip install opendbc "
        "(setup.py's extra 'opendbc'), or give the DBC file: can.dbc FILE with can.signals MAP.yaml "
        "instead of can.profile")
