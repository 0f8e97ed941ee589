"""control.methods: FilterMethod validation, the built-ins' declared behaviour, the registry."""

from __future__ import annotations

import pytest

from zcbf_gym.common.robot_spec import TURTLEBOT3_BURGER
from zcbf_gym.control import methods
from zcbf_gym.control.filter import FILTER_METHODS, SafetyFilter
from zcbf_gym.control.methods import (
    FilterMethod,
    as_filter_method,
    filter_method_names,
    get_filter_method,
    register_filter_method,
)

BUILTINS = ("cbf-zone", "mpc-zone", "cbf-all", "mpc-all", "none")


@pytest.fixture
def registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """A copy of the registry for the test: its registrations do not outlive it."""
    monkeypatch.setattr(methods, "_REGISTRY", dict(methods._REGISTRY))


def test_builtins_come_first_with_their_labels_and_behaviour() -> None:
    assert filter_method_names()[:5] == BUILTINS == FILTER_METHODS
    labels = {name: get_filter_method(name).label for name in BUILTINS}
    assert labels == {"cbf-zone": "MPC-CBF-Zone", "mpc-zone": "MPC-Zone", "cbf-all": "CBF-All",
                      "mpc-all": "MPC-All", "none": "Nominal (unfiltered)"}  # fmt: skip
    backup = {name for name in BUILTINS if get_filter_method(name).uses_backup}
    assert backup == {"cbf-zone", "mpc-zone", "mpc-all"}
    in_zones = {name for name in BUILTINS if get_filter_method(name).filters_in_zones}
    assert in_zones == {"cbf-zone", "mpc-zone"}
    margin = {name for name in BUILTINS if get_filter_method(name).backup_margin}
    assert margin == {"cbf-zone", "mpc-zone"}  # mpc-all's backup keeps only r + R_safe


@pytest.mark.usefixtures("registry")
def test_register_adds_a_live_name_and_refuses_duplicates() -> None:
    method = FilterMethod("qp-safe", "QP (unblended)", blend="safe")
    assert register_filter_method(method) is method
    assert filter_method_names()[-1] == "qp-safe" and get_filter_method("qp-safe") is method
    with pytest.raises(ValueError, match="'qp-safe' is already registered"):
        register_filter_method(FilterMethod("qp-safe", "Other"))
    other = FilterMethod("qp-safe", "Other")
    assert register_filter_method(other, replace=True) is get_filter_method("qp-safe")
    assert filter_method_names().count("qp-safe") == 1


@pytest.mark.usefixtures("registry")
def test_register_checks_its_arguments() -> None:
    with pytest.raises(TypeError, match="method must be a FilterMethod"):
        register_filter_method("cbf-zone")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="replace must be a bool"):
        register_filter_method(FilterMethod("x", "X"), replace=1)  # type: ignore[arg-type]
    assert "x" not in filter_method_names()


def test_unknown_names_list_the_known_ones() -> None:
    with pytest.raises(ValueError, match="unknown filter method 'magic'; known: cbf-zone, "):
        get_filter_method("magic")
    with pytest.raises(TypeError, match="name must be a str"):
        get_filter_method(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"unknown filter method 'magic'; known: .*mpc-all"):
        SafetyFilter(TURTLEBOT3_BURGER, method="magic")
    with pytest.raises(TypeError, match="method must be a filter method name or a FilterMethod"):
        SafetyFilter(TURTLEBOT3_BURGER, method=3)  # type: ignore[arg-type]


def test_as_filter_method_takes_a_name_or_an_object() -> None:
    unregistered = FilterMethod("not-registered", "Mine")
    assert as_filter_method(unregistered) is unregistered
    assert as_filter_method("none") is get_filter_method("none")
    assert SafetyFilter(TURTLEBOT3_BURGER, method=unregistered).method == "not-registered"


@pytest.mark.parametrize(
    ("fields", "error", "message"),
    [
        ({"name": 3}, TypeError, "FilterMethod.name must be a str"),
        ({"name": ""}, ValueError, "FilterMethod.name must be letters"),
        ({"name": "a,b"}, ValueError, "FilterMethod.name must be letters"),
        ({"name": "-x"}, ValueError, "starting with a letter or digit"),
        ({"label": None}, TypeError, "FilterMethod.label must be a str"),
        ({"label": "  "}, ValueError, "FilterMethod.label must be a non-empty string"),
        ({"zones": 1}, TypeError, "FilterMethod.zones must be a bool"),
        ({"stuck_backup": "yes"}, TypeError, "FilterMethod.stuck_backup must be a bool"),
        ({"backup_margin": None}, TypeError, "FilterMethod.backup_margin must be a bool"),
        ({"safe_input": "mpc"}, ValueError, "FilterMethod.safe_input must be one of 'qp', "),
        ({"safe_input": 0}, TypeError, "FilterMethod.safe_input must be one of"),
        ({"blend": "half"}, ValueError, "FilterMethod.blend must be one of 'zone', 'safe'"),
        ({"stuck_backup": True, "safe_input": "backup"}, ValueError,
         "stuck_backup needs safe_input='qp'"),
        ({"zones": False}, ValueError, "blend='zone' needs zones=True"),
        ({"backup_margin": True}, ValueError, "backup_margin needs a method that uses the"),
    ],
)  # fmt: skip
def test_bad_fields_are_refused(fields: dict, error: type[Exception], message: str) -> None:
    with pytest.raises(error, match=message):
        FilterMethod(**{"name": "m", "label": "M", **fields})


def test_methods_are_frozen_and_normalise_numpy_bools() -> None:
    import dataclasses

    import numpy as np

    method = FilterMethod("m", "M", zones=np.bool_(True))
    assert method.zones is True
    with pytest.raises(dataclasses.FrozenInstanceError):
        method.zones = False  # type: ignore[misc]
