"""``offboard bench``: the output's schema and sanity (finite, positive), the flooder's junk, the lateness
statistic. Speed itself is never asserted (it describes a machine, not the code)."""

from __future__ import annotations

import datetime
import json
import math
import socket

import pytest

from offboard.bench.flood import KINDS, flood, junk_pool
from offboard.cli import main
from offboard.daemon.schedulers import LoopStats
from offboard.mavlink.codec import MavCodec

CONTROLLER = [f"controller.{v}_{o}_step_us" for v in ("robust", "paper", "pid") for o in ("torque", "rates")]
EXPECTED = [
    *CONTROLLER, "ndo.step_us", "paper_sim.wall_s", "paper_sim.x_realtime",
    *(f"physics.{c}_step_us" for c in ("hover", "wind", "wind_disturbances", "aggressive")),
    "mock_lockstep.alone_x_realtime", "mock_lockstep.alone_us_per_frame",
    "mock_lockstep.alone_default_estimator_x_realtime", "mock_lockstep.closed_loop_udp_x_realtime",
    "mock_lockstep.closed_loop_mock_own_x_realtime", "mock_lockstep.free_run_x_realtime",
    "mock_lockstep.handshake_raw_us", "mock_lockstep.handshake_mavconnection_us",
    "daemon_lockstep_250hz.x_realtime", "daemon_lockstep_250hz.sim_s", "daemon_lockstep_250hz.latency_p99_ms",
    "replay.mcap_exact_compare_only_x_realtime", "replay.mcap_exact_with_out_x_realtime",
    "replay.tlog_openloop_with_out_x_realtime", "dataflash_replay.x_realtime", "dataflash_replay.cpu_x_realtime",
    "memory.peak_rss_bench_process_mib",
]


@pytest.mark.slow
def test_bench_quick_writes_a_complete_finite_bench_json(tmp_path, capsys):
    assert main(["bench", "--quick", "--no-realtime", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "bench.json").read_text())
    printed = capsys.readouterr().out
    assert doc["schema_version"] == 1 and doc["quick"] is True and doc["realtime"] is False
    datetime.datetime.fromisoformat(doc["date_utc"])
    m = doc["machine"]
    assert m["cpu_model"] and m["cores"] >= 1 and m["python"].split()[1].startswith("3.") and m["os"]
    if doc["git"] is not None:
        assert len(doc["git"]["commit"]) == 40 and isinstance(doc["git"]["modified_files"], bool)
    res = doc["results"]
    missing = [k for k in EXPECTED if k not in res]
    assert not missing, missing
    assert not any(k.startswith("daemon_realtime") or k.startswith("daemon_flood") for k in res)  # --no-realtime
    for key, value in res.items():
        assert isinstance(value, float) and math.isfinite(value), key
        assert value >= 0 if key.endswith("_count") else value > 0, (key, value)
    # The lockstep flight flew the mission; its ticks are granted, so no wall-clock lateness is counted.
    assert doc["details"]["daemon_lockstep_250hz"]["reason"] == "mission complete"
    assert "daemon_lockstep_250hz.late_setpoints_count" not in res
    # Peak memory is named for what it measures, and the per-section peaks never decrease.
    after = list(doc["details"]["memory"]["peak_rss_bench_process_after_section_mib"].values())
    assert after == sorted(after) and after[-1] <= res["memory.peak_rss_bench_process_mib"]
    # The table shows every result.
    for key in res:
        assert key.split(".", 1)[1] in printed, key


def test_junk_pool_is_what_it_claims():
    pool = junk_pool(600, seed=3, vehicle_sysid=1)
    kinds = {k for k, _ in pool}
    assert kinds == set(KINDS)
    codec = MavCodec(1, 191)
    for kind, data in pool:
        msgs = codec.decode(data, datagram=True)
        if kind == "other_sysid":
            assert len(msgs) == 1 and msgs[0].get_srcSystem() != 1, kind
        elif kind == "unknown_id":
            assert data[0] == 0xFD and len(data) == 12 + data[1] and msgs == []
    assert codec.stats.frames_bad > 0
    assert junk_pool(50, seed=3) == junk_pool(50, seed=3)  # deterministic


def test_flood_accounts_for_what_it_sent():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx:
        rx.bind(("127.0.0.1", 0))
        rx.setblocking(False)
        port = rx.getsockname()[1]
        report = flood("127.0.0.1", port, 2000.0, 0.05, junk_pool(64))
        received = 0
        while True:
            try:
                rx.recv(2048)
            except BlockingIOError:
                break
            received += 1
    assert report["sent_frames"] == sum(report["sent_by_kind"].values()) > 0
    assert received == report["sent_frames"]  # loopback, a few dozen datagrams: nothing lost
    assert report["achieved_fps"] == pytest.approx(report["sent_frames"] / report["elapsed_s"])


def test_lateness_statistic_counts_setpoints_later_than_one_period():
    st = LoopStats(period_s=0.004, lateness_s=[0.0002, 0.0039, 0.0041, 0.0120])
    s = st.summary()
    assert s.late_setpoints == 2
    assert s.lateness_max_ms == pytest.approx(12.0)
    assert LoopStats().summary().late_setpoints is None  # lockstep: nothing measured
