"""The metrics endpoint: served on loopback, text exposition with the daemon's metric names."""

from __future__ import annotations

import urllib.request

from supervisor.config.daemon import MetricsConfig
from supervisor.daemon.metrics import DaemonMetrics


def test_endpoint_serves_the_daemon_metrics_on_loopback() -> None:
    metrics = DaemonMetrics()
    bound = metrics.serve(MetricsConfig(port=0))
    try:
        assert bound is not None and bound[0] == "127.0.0.1"
        metrics.state.state("idle")
        metrics.transitions.labels(to="idle", cause="reset").inc()
        metrics.latency.labels(stage="core").observe(0.0004)
        body = urllib.request.urlopen(f"http://127.0.0.1:{bound[1]}/metrics", timeout=5).read().decode()
    finally:
        metrics.close()

    assert 'gesture_supervisor_state{gesture_supervisor_state="idle"} 1.0' in body
    assert 'gesture_supervisor_transitions_total{cause="reset",to="idle"} 1.0' in body
    assert 'gesture_supervisor_stage_latency_seconds_bucket{le="0.001",stage="core"} 1.0' in body


def test_cumulative_totals_from_other_components_only_advance() -> None:
    metrics = DaemonMetrics()

    metrics.set_total(metrics.can_errors, 3, "can")
    metrics.set_total(metrics.can_errors, 2, "can")  # a restarted counter never goes back
    metrics.set_total(metrics.can_errors, 5, "can")

    assert "gesture_supervisor_can_errors_total 5.0" in metrics.render().decode()


def test_a_taken_port_is_reported_not_raised() -> None:
    first = DaemonMetrics()
    bound = first.serve(MetricsConfig(port=0))
    assert bound is not None
    try:
        assert DaemonMetrics().serve(MetricsConfig(port=bound[1])) is None
    finally:
        first.close()
