"""Filter methods as registered objects: what :class:`~zcbf_gym.control.filter.SafetyFilter`
does with the barriers, declared in a :class:`FilterMethod` and looked up by name.

Every step the filter builds one barrier per track on the look-ahead point; a method then
declares which tracks are active (``zones``), what gives the safe input ``u_s`` while tracks
are active (``safe_input``), whether the stuck test engages the backup MPC
(``stuck_backup``), how ``u_s`` is blended with the nominal input (``blend``:
``u* = (1 - rho) u_s + rho u_nom``) and whether the backup keeps the buffer margin
(``backup_margin``). The built-ins (paper names in brackets):

- ``"cbf-zone"``: the full method (paper: MPC-CBF-Zone): QP in the zones, backup when stuck.
  Beyond the paper, the stuck robot's backup MPC heads for a free detour waypoint rather
  than the goal (its goal cost has a local minimum in front of a blocking obstacle), and is
  released once the straight way to the goal is free again (:mod:`detour`).
- ``"mpc-zone"``: the backup MPC whenever the robot is in a zone (paper: MPC-Zone).
- ``"cbf-all"``: the classic CBF-QP, every track active on ``h`` itself (no margin, no
  zones, ``rho = 0``).
- ``"mpc-all"``: the D-CBF MPC with the nearest tracks at every step (paper: MPC-All).
- ``"none"``: pass-through; perception and barriers still run for the diagnostics.

A new method is one registration, e.g. in a plugin module (``zcbf-gym evaluate --plugin
MODULE``)::

    register_filter_method(FilterMethod("cbf-zone-nobackup", "CBF-Zone (no backup)"))

:func:`filter_method_names` is the live list: it includes methods registered after import.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from zcbf_gym.common.validation import check_bool, check_choice, check_instance

__all__ = [
    "BLENDS",
    "BLEND_NOMINAL",
    "BLEND_SAFE",
    "BLEND_ZONE",
    "SAFE_INPUTS",
    "SAFE_INPUT_BACKUP",
    "SAFE_INPUT_BACKUP_ALWAYS",
    "SAFE_INPUT_PASS_THROUGH",
    "SAFE_INPUT_QP",
    "FilterMethod",
    "as_filter_method",
    "filter_method_names",
    "get_filter_method",
    "register_filter_method",
]

#: ``u_s`` from the CBF-QP over the active rows.
SAFE_INPUT_QP = "qp"
#: ``u_s`` from the backup MPC while any track is active (the nominal input otherwise).
SAFE_INPUT_BACKUP = "backup"
#: ``u_s`` from the backup MPC at every step, tracks active or not.
SAFE_INPUT_BACKUP_ALWAYS = "backup-always"
#: ``u_s = u_nom``: nothing is solved (perception and barriers still run).
SAFE_INPUT_PASS_THROUGH = "pass-through"
SAFE_INPUTS = (SAFE_INPUT_QP, SAFE_INPUT_BACKUP, SAFE_INPUT_BACKUP_ALWAYS, SAFE_INPUT_PASS_THROUGH)

#: ``rho = rho_bar``, the zone weight (:func:`~zcbf_gym.control.zones.activate_zones`).
BLEND_ZONE = "zone"
#: ``rho = 0``: ``u_s`` alone.
BLEND_SAFE = "safe"
#: ``rho = 1``: ``u_nom`` alone.
BLEND_NOMINAL = "nominal"
BLENDS = (BLEND_ZONE, BLEND_SAFE, BLEND_NOMINAL)

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


@dataclass(frozen=True)
class FilterMethod:
    """One filter method: a name and the declared behaviour of the filter's control law.

    Attributes:
        name: the id (``SafetyFilter(method=...)``, ``--filter``, ``--methods``, file
            names): letters, digits, ``_``, ``.``, ``-``, starting with a letter or digit.
        label: the name in tables and legends (e.g. ``"MPC-CBF-Zone"``).
        zones: True: the buffer zones decide the active tracks (``h_hat = h - c_k`` in the
            rows, a track is active inside its zone). False: every track is active on
            ``h`` itself.
        safe_input: what gives ``u_s``, one of :data:`SAFE_INPUTS`.
        stuck_backup: the stuck test engages the backup MPC toward a detour waypoint
            (only with ``safe_input="qp"``: it watches the QP's override).
        blend: the weight ``rho`` of ``u_nom``, one of :data:`BLENDS`; ``"zone"`` needs
            ``zones``.
        backup_margin: the backup MPC keeps ``buffer_margin`` beyond the body clearance
            (:meth:`~zcbf_gym.control.config.FilterConfig.backup_clearance`); only for a
            method that uses the backup.

    Raises:
        TypeError: a field of the wrong kind.
        ValueError: a malformed name, an empty label, an unknown choice or a combination
            the filter cannot run.
    """

    name: str
    label: str
    zones: bool = True
    safe_input: str = SAFE_INPUT_QP
    stuck_backup: bool = False
    blend: str = BLEND_ZONE
    backup_margin: bool = False

    def __post_init__(self) -> None:
        owner = "FilterMethod"
        check_instance(owner, "name", self.name, str)
        if not _NAME.fullmatch(self.name):
            raise ValueError(
                f"{owner}.name must be letters, digits, '_', '.' or '-' (starting with a "
                f"letter or digit), got {self.name!r}"
            )
        check_instance(owner, "label", self.label, str)
        if not self.label.strip():
            raise ValueError(f"{owner}.label must be a non-empty string, got {self.label!r}")
        for flag in ("zones", "stuck_backup", "backup_margin"):
            object.__setattr__(self, flag, check_bool(owner, flag, getattr(self, flag)))
        check_choice(owner, "safe_input", self.safe_input, SAFE_INPUTS)
        check_choice(owner, "blend", self.blend, BLENDS)
        self._check_combination()

    def _check_combination(self) -> None:
        if self.stuck_backup and self.safe_input != SAFE_INPUT_QP:
            raise ValueError(
                f"FilterMethod.stuck_backup needs safe_input={SAFE_INPUT_QP!r} (the stuck "
                f"test watches the QP's override), got {self.safe_input!r}"
            )
        if self.blend == BLEND_ZONE and not self.zones:
            raise ValueError(
                f"FilterMethod.blend={BLEND_ZONE!r} needs zones=True (the weight is the "
                "zones'); use 'safe' or 'nominal'"
            )
        if self.backup_margin and not self.uses_backup:
            raise ValueError(
                "FilterMethod.backup_margin needs a method that uses the backup MPC "
                "(safe_input 'backup'/'backup-always' or stuck_backup)"
            )

    @property
    def uses_backup(self) -> bool:
        """Whether the backup MPC may run (the filter then builds one)."""
        return self.stuck_backup or self.safe_input in (
            SAFE_INPUT_BACKUP,
            SAFE_INPUT_BACKUP_ALWAYS,
        )

    @property
    def filters_in_zones(self) -> bool:
        """Whether the buffer zones shape what the filter does (not just its diagnostics):
        zones on and something solved. The overlays draw the zone rings for these."""
        return self.zones and self.safe_input != SAFE_INPUT_PASS_THROUGH


_REGISTRY: dict[str, FilterMethod] = {}


def register_filter_method(method: FilterMethod, *, replace: bool = False) -> FilterMethod:
    """Add ``method`` to the registry under its name and return it.

    Raises:
        TypeError: ``method`` is not a :class:`FilterMethod`, or ``replace`` not a bool.
        ValueError: the name is taken and ``replace`` is False.
    """
    check_instance("", "method", method, FilterMethod)
    if not check_bool("", "replace", replace) and method.name in _REGISTRY:
        raise ValueError(
            f"filter method {method.name!r} is already registered (pass replace=True to replace it)"
        )
    _REGISTRY[method.name] = method
    return method


def get_filter_method(name: str) -> FilterMethod:
    """The registered method called ``name``.

    Raises:
        TypeError: ``name`` is not a string.
        ValueError: no method has that name (the message lists the known ones).
    """
    check_instance("", "name", name, str)
    if name not in _REGISTRY:
        raise ValueError(
            f"unknown filter method {name!r}; known: {', '.join(filter_method_names())}"
        )
    return _REGISTRY[name]


def as_filter_method(method: str | FilterMethod) -> FilterMethod:
    """``method`` itself if it is a :class:`FilterMethod` (registered or not), else the
    registered one of that name (errors as :func:`get_filter_method`)."""
    if isinstance(method, FilterMethod):
        return method
    if not isinstance(method, str):
        raise TypeError(f"method must be a filter method name or a FilterMethod, got {method!r}")
    return get_filter_method(method)


def filter_method_names() -> tuple[str, ...]:
    """The names of the registered methods, in registration order (built-ins first)."""
    return tuple(_REGISTRY)


for _builtin in (
    FilterMethod("cbf-zone", "MPC-CBF-Zone", stuck_backup=True, backup_margin=True),
    FilterMethod("mpc-zone", "MPC-Zone", safe_input=SAFE_INPUT_BACKUP, backup_margin=True),
    FilterMethod("cbf-all", "CBF-All", zones=False, blend=BLEND_SAFE),
    FilterMethod("mpc-all", "MPC-All", zones=False, safe_input=SAFE_INPUT_BACKUP_ALWAYS,
                 blend=BLEND_SAFE),
    FilterMethod("none", "Nominal (unfiltered)", safe_input=SAFE_INPUT_PASS_THROUGH,
                 blend=BLEND_NOMINAL),
):  # fmt: skip
    register_filter_method(_builtin)
del _builtin
#: The built-in methods' names, in their order (registered above, before any plugin).
BUILTIN_FILTER_METHODS = filter_method_names()
