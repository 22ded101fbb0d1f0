"""The real-robot latency model of `raps bench episode`: pure arithmetic, no simulator (but one env build
for the suite's own protocol)."""

import math

import pytest

from raps.bench.episode import suite_protocol
from raps.bench.latency import (
    PAPER_CONTROL_PERIOD_S,
    PAPER_PER_DECISION_S,
    PAPER_PRIMITIVE_EPISODE_S,
    PAPER_PROTOCOL,
    PAPER_RAW_EPISODE_S,
    ROUND_TRIPS_S,
    EpisodeProtocol,
    RobotLatency,
    Scenario,
    calibrate,
    model_lines,
    primitive_episode_seconds,
    raw_episode_seconds,
    round_trip_for_speedup,
    speedup,
    speedup_table,
)

PAPER_RATIO = PAPER_RAW_EPISODE_S / PAPER_PRIMITIVE_EPISODE_S


def test_paper_protocol_ratio_under_stated_parameters():
    latency = RobotLatency(
        control_period_s=0.001, policy_latency_s=0.002, round_trip_s=0.020, image_capture_s=0.008
    )
    # raw: 500 x (1 + 30) ms = 15.5 s; primitives: 5 x (200 x 1 + 30) ms = 1.15 s.
    assert raw_episode_seconds(latency, PAPER_PROTOCOL) == pytest.approx(15.5)
    assert primitive_episode_seconds(latency, PAPER_PROTOCOL) == pytest.approx(1.15)
    assert speedup(latency) == pytest.approx(15.5 / 1.15)


def test_calibration_reproduces_both_paper_episode_times():
    assert PAPER_CONTROL_PERIOD_S == pytest.approx((0.51 / 5 - 16.49 / 500) / 199)
    latency = RobotLatency(
        control_period_s=PAPER_CONTROL_PERIOD_S,
        policy_latency_s=0.0,
        round_trip_s=PAPER_PER_DECISION_S,
        image_capture_s=0.0,
    )
    assert raw_episode_seconds(latency, PAPER_PROTOCOL) == pytest.approx(PAPER_RAW_EPISODE_S)
    assert primitive_episode_seconds(latency, PAPER_PROTOCOL) == pytest.approx(PAPER_PRIMITIVE_EPISODE_S)
    with pytest.raises(ValueError, match="non-negative"):
        calibrate(PAPER_PROTOCOL, 16.49, 50.0)  # slower primitives than 200 raw steps each: no fit


def test_round_trip_for_the_papers_32x():
    latency = RobotLatency()
    needed = round_trip_for_speedup(PAPER_RATIO, latency)
    assert needed == pytest.approx(PAPER_PER_DECISION_S - latency.policy_latency_s - latency.image_capture_s)
    assert 0 < needed < 0.1
    assert speedup(latency.replace(round_trip_s=needed)) == pytest.approx(PAPER_RATIO)
    with pytest.raises(ValueError, match="below raw_steps / decisions = 100"):
        round_trip_for_speedup(100.0, latency)
    with pytest.raises(ValueError, match="no round trip >= 0"):
        round_trip_for_speedup(5.0, latency)  # policy + image capture alone already give more


def test_speedup_rises_with_the_round_trip_towards_raw_steps_over_decisions():
    latency = RobotLatency()
    ratios = [speedup(latency.replace(round_trip_s=r)) for r in ROUND_TRIPS_S]
    assert all(a < b for a, b in zip(ratios, ratios[1:]))
    assert speedup(latency.replace(round_trip_s=1e9)) == pytest.approx(500 / 5, rel=1e-6)
    assert all(r < 100 for r in ratios)


@pytest.mark.parametrize("control_period_s", [PAPER_CONTROL_PERIOD_S, 0.004])
def test_zero_latencies_leave_the_low_level_action_count(control_period_s):
    latency = RobotLatency(control_period_s, policy_latency_s=0.0, round_trip_s=0.0, image_capture_s=0.0)
    assert speedup(latency) == pytest.approx(500 / (5 * 200))
    # A raw step of 5 low-level actions (Meta-World's frame skip) costs 5 times as long.
    five = EpisodeProtocol(decisions=5, low_level_per_decision=200, raw_steps=500, low_level_per_raw_step=5)
    assert speedup(latency, five) == pytest.approx(5 * 500 / (5 * 200))
    with pytest.raises(ValueError, match="episodes take no time"):
        speedup(latency.replace(control_period_s=0.0))


@pytest.mark.parametrize("name", ["control_period_s", "policy_latency_s", "round_trip_s", "image_capture_s"])
@pytest.mark.parametrize("bad", [-0.001, math.nan, math.inf, "1", True])
def test_bad_latency_parameters_name_themselves(name, bad):
    with pytest.raises(ValueError, match=f"{name} must be a finite number >= 0"):
        RobotLatency(**{name: bad})
    with pytest.raises(ValueError, match=name):
        RobotLatency().replace(**{name: bad})


@pytest.mark.parametrize(
    "changes, name",
    [
        ({"decisions": 0}, "decisions"),
        ({"raw_steps": 2.5}, "raw_steps"),
        ({"low_level_per_decision": -1.0}, "low_level_per_decision"),
        ({"low_level_per_raw_step": math.nan}, "low_level_per_raw_step"),
    ],
)
def test_bad_protocols_name_the_field(changes, name):
    fields = {"decisions": 5, "low_level_per_decision": 200, "raw_steps": 500} | changes
    with pytest.raises(ValueError, match=name):
        EpisodeProtocol(**fields)


def test_table_and_report_lines():
    latency = RobotLatency()
    table = speedup_table([Scenario("paper", PAPER_PROTOCOL, latency)])
    assert table[0] == "| round trip (ms) | paper |"
    assert [row.split(" | ")[0] for row in table[2:]] == ["| 0", "| 5", "| 20", "| 50", "| 100"]
    assert table[4] == f"| 20 | {speedup(latency.replace(round_trip_s=0.02)):.1f}x |"
    ours = EpisodeProtocol(decisions=5, low_level_per_decision=410, raw_steps=500, low_level_per_raw_step=5)
    text = "\n".join(model_lines(ours, 0.0025, latency))
    needed = round_trip_for_speedup(PAPER_RATIO, latency)
    assert f"**{needed * 1e3:.2f} ms**" in text
    for word in ("assumed", "control period", "policy latency", "image capture", "round trip"):
        assert word in text
    assert "| 100 | 63.3x |" in text  # paper protocol, default parameters, 100 ms round trip
    assert "5 x 410 x 2.5 ms vs 500 x 12.5 ms" in text


def test_suite_protocol_of_metaworld():
    import raps

    env = raps.make("metaworld-drawer-close", obs="state")
    protocol, low_level_step_s = suite_protocol(env)
    env.close()
    # 8 primitives of 300 steps, release 200, top_grasp 1500 (the README's primitive table).
    assert protocol == EpisodeProtocol(
        decisions=5, low_level_per_decision=410.0, raw_steps=500, low_level_per_raw_step=5.0
    )
    assert low_level_step_s == pytest.approx(0.0025)


def test_import_time_benchmark_reports_no_heavy_package_for_the_configs():
    from raps.bench import imports

    result = imports.run(modules=("raps.train",), repeats=1, write=False)
    assert result["raps.train"]["heavy"] == []
    # It does see a heavy import where there is one.
    assert "metaworld" in imports.heavy_imports("metaworld.env_dict")
