"""Real-time mode: the plant's wall timer paces the whole graph at 1/Ts = 100 Hz."""

import numpy as np


def test_realtime_graph_runs_theta_u_delta_hat_at_100_hz_within_2_percent(graph):
    g = graph({"simulation.t_end": 1000.0}, mode="realtime")
    assert g.run(until=lambda: g.observer.count("/theta") >= 1050, timeout=20) == "done"
    result = g.stop()
    seen = result.observed
    assert result.exit_codes == {"plant": 0, "controller": 0, "extremum_seeker": 0}, (result.killed, result.logs)
    theta_times = seen.receive_times["/theta"]
    steady = (theta_times[0] + 0.5, theta_times[-1])      # u(0) precedes the plant's first step
    rates = {topic: seen.rate_hz(topic, window=steady) for topic in ("/theta", "/u", "/delta_hat")}
    for topic, rate in rates.items():
        assert seen.counts[topic] >= 1000, topic      # ≥ 10 s of samples
        assert abs(rate - 100.0) <= 2.0, f"{topic}: {rates}"
    for name in ("theta", "u", "delta_hat"):
        assert np.all(np.isfinite(seen.series(name))), name
    assert "realtime statistics" in result.logs["plant"]
