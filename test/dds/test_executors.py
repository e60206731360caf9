"""Each executor (``SKID_MONITOR_EXECUTOR``) and every rclpy fallback (``SKID_MONITOR_FALLBACKS=all``:
the ones Humble needs) give the installed node the same outputs as the offline replay, over real DDS
in lock-step (``test_node_dds.drive_lockstep``), and the start-up log names each choice."""

from __future__ import annotations

import pytest
from test_node_dds import assert_matches_offline, drive_lockstep, sim_params

from skid_monitor.ros.compat import FEATURES
from skid_monitor.sim import simulator as sim

pytestmark = pytest.mark.dds
NODE = "/skid_monitor"
POLLED_WARNING = "polled subscriptions unavailable"


def _set_integer_phi(peer, value: int):
    """``ros2 param set skid_monitor phi 1``: an integer for the double parameter (the pre-set callback
    makes it a double); returns (result, phi read back)."""
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.parameter import Parameter, parameter_value_to_python

    msg = Parameter("phi", Parameter.Type.INTEGER, value).to_parameter_msg()
    res = peer.call(SetParameters, f"{NODE}/set_parameters", SetParameters.Request(parameters=[msg]))
    got = peer.call(GetParameters, f"{NODE}/get_parameters", GetParameters.Request(names=["phi"]))
    return res.results[0], parameter_value_to_python(got.values[0])


@pytest.mark.parametrize(("env", "executor"), [
    ({}, "SingleThreadedExecutor"),  # the default, auto, on sim time
    ({"SKID_MONITOR_EXECUTOR": "events"}, "EventsExecutor"),
    ({"SKID_MONITOR_EXECUTOR": "single"}, "SingleThreadedExecutor"),
    ({"SKID_MONITOR_EXECUTOR": "multi"}, "MultiThreadedExecutor (2 threads)"),
    ({"SKID_MONITOR_FALLBACKS": "all", "SKID_MONITOR_EXECUTOR": "events"}, "SingleThreadedExecutor"),
], ids=["auto", "events", "single", "multi", "fallbacks"])
def test_every_executor_and_fallback_gives_the_same_outputs(env, executor, start_node, dds_peer, ros_domain,
                                                            tmp_path):
    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    path, params = sim_params(run, tmp_path)
    node = start_node(ros_domain, ros_args=["--params-file", str(path)], env=env)
    peer = dds_peer(ros_domain)
    outs, offline = drive_lockstep(peer, run.samples, params)
    assert any(r.skid_risk for r in offline)
    assert_matches_offline(outs, offline)

    # the parameter callbacks (pre-set: integer → double, on-set: checked, post-set: applied)
    result, phi = _set_integer_phi(peer, 1)
    assert result.successful, result.reason
    assert phi == 1.0 and isinstance(phi, float)
    result, phi = _set_integer_phi(peer, -3)  # refused by the on-set check: the old value stays
    assert not result.successful and "phi" in result.reason and phi == 1.0

    assert node.stop() == 0
    err = node.stderr()
    assert "Traceback" not in err, err
    start = next(line for line in err.splitlines() if "rclpy " in line and "executor" in line)
    assert f"executor {executor};" in start, start
    if "SKID_MONITOR_FALLBACKS" in env:
        assert set(start.split("fallbacks: ")[1].strip().split(", ")) == set(FEATURES), start
        for feature in FEATURES.values():
            if feature.role != "executor":
                assert f"{feature.role}: {feature.instead}" in start, start
        warnings = [line for line in err.splitlines() if POLLED_WARNING in line]
        assert len(warnings) == 1 and "SKID_MONITOR_FALLBACKS" in warnings[0], err
    else:
        assert "fallbacks: none" in start, start
        assert POLLED_WARNING not in err, err  # Jazzy's four-argument Subscription included


def test_an_unknown_executor_is_refused_in_one_line(start_node, ros_domain):
    node = start_node(ros_domain, env={"SKID_MONITOR_EXECUTOR": "event"})
    assert node.wait(timeout=30) == 2, node.stderr()
    err = node.stderr().strip()
    assert err.splitlines() == [err] and "SKID_MONITOR_EXECUTOR=event" in err and "events" in err, err


def test_an_unknown_fallback_is_refused_in_one_line(start_node, ros_domain):
    node = start_node(ros_domain, env={"SKID_MONITOR_FALLBACKS": "polled"})
    assert node.wait(timeout=30) == 2, node.stderr()
    err = node.stderr().strip()
    assert err.splitlines() == [err] and "SKID_MONITOR_FALLBACKS" in err and "polled_inputs" in err, err
