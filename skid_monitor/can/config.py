"""Which DBC and signal map to use, and the parameters that go with them.

Parameters are layered: defaults < the profile's ``params`` overlay < the user's parameter file
(only the names it sets) < command-line options (``--phi``). So a profile's typical steering ratio
and drive apply unless the user sets them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from skid_monitor.can.dbc_cache import DbcLayout, load_layout
from skid_monitor.can.profiles import load_dbc, load_profile, resolve_dbc
from skid_monitor.can.signal_map import SignalMap, load_signal_map
from skid_monitor.core import params as P  # noqa: N812
from skid_monitor.errors import ParameterError, UserError
from skid_monitor.io.param_files import read_params_file

if TYPE_CHECKING:
    from skid_monitor.can.decoder import Decoder


@dataclass
class CanSetup:
    """A resolved CAN input: signal map, DBC, effective (validated) parameters and warnings.

    ``layout`` is what the decoder reads of the DBC (cached on disk, no cantools import:
    :mod:`skid_monitor.can.dbc_cache`); ``db``, the full cantools database, is loaded on first use.
    """

    smap: SignalMap
    dbc_path: Path
    layout: DbcLayout
    params: dict[str, P.Value]
    source: str  # 'profile toyota' or the map's path
    warnings: list[str] = field(default_factory=list)

    @property
    def db(self) -> Any:
        """The cantools ``Database`` of the DBC (parsed on first use, then cached in the process)."""
        return load_dbc(self.dbc_path)

    def decoder(self, *, fast: bool = True) -> Decoder:
        """A new decoder of this setup (``fast`` False: cantools decodes every frame, the reference)."""
        from skid_monitor.can.decoder import Decoder

        return Decoder(self.layout, self.smap, self.params, fast=fast)


def profile_overlay(profile: str) -> dict[str, Any]:
    """The parameter overlay of a shipped profile ({} for an empty name)."""
    return dict(load_profile(profile).params or {}) if profile else {}


CLI_NAMES = ("--profile", "--dbc", "--signals")  # how the user names the three, in the messages
PARAM_NAMES = ("can.profile", "can.dbc", "can.signals")


def _select(profile: str, dbc: str, signals: str,
            names: tuple[str, str, str] = CLI_NAMES) -> tuple[SignalMap, Path, str]:
    n_profile, n_dbc, n_signals = names
    if profile and (dbc or signals):
        raise UserError(f"give either {n_profile} or {n_dbc} with {n_signals}, not both")
    if profile:
        smap = load_profile(profile)
        instead = f"{n_dbc} FILE with {n_signals} MAP.yaml instead of {n_profile}"
        return smap, resolve_dbc(smap.dbc, f"{n_profile} {profile}", instead), f"profile {profile}"
    if bool(dbc) != bool(signals):
        raise UserError(f"{n_dbc} and {n_signals} go together (or use {n_profile} NAME)")
    if not dbc:
        raise UserError(f"no CAN signal source: give {n_profile} NAME or {n_dbc} FILE with {n_signals} MAP.yaml")
    smap = load_signal_map(signals)
    return smap, resolve_dbc(dbc), str(signals)


def resolve(profile: str = "", dbc: str = "", signals: str = "", params_file: str | Path | None = None,
            overrides: Mapping[str, Any] | None = None) -> CanSetup:
    """The offline setup: the CAN source from the arguments, else from the parameter file's can.*."""
    user: dict[str, Any] = {}
    if params_file:
        path = Path(params_file)
        user = read_params_file(path)
        for name, value in user.items():  # the user's own mistakes, reported against their file
            spec = P.SPECS.get(name)
            try:
                if spec is None:
                    raise ParameterError(f"unknown parameter {name!r}")
                spec.check(value)
            except ParameterError as exc:
                raise ParameterError(f"{path}: {exc}") from None
    if not (profile or dbc or signals):
        profile = str(user.get("can.profile", "") or "")
        dbc = str(user.get("can.dbc", "") or "")
        signals = str(user.get("can.signals", "") or "")
    smap, dbc_path, source = _select(profile, dbc, signals)
    layered = {**(smap.params or {}), **user, **(overrides or {})}
    try:
        values = P.validate(layered)
    except ParameterError as exc:
        raise ParameterError(f"{source} with your parameters: {exc}") from None
    setup = CanSetup(smap, dbc_path, load_layout(dbc_path), values, source)
    setup.warnings = list(setup.decoder().warnings)  # also checks the map against the DBC
    return setup


def setup_from_params(values: Mapping[str, Any]) -> CanSetup:
    """The setup for already-effective parameters (the node's): can.profile or can.dbc + can.signals.

    The profile's overlay is NOT applied here; a caller that wants it merges ``profile_overlay``
    under the user's parameters first.
    """
    profile, dbc, signals = (str(values.get(name, "") or "") for name in PARAM_NAMES)
    smap, dbc_path, source = _select(profile, dbc, signals, PARAM_NAMES)
    setup = CanSetup(smap, dbc_path, load_layout(dbc_path), dict(values), source)
    setup.warnings = list(setup.decoder().warnings)
    return setup
