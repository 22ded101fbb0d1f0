"""The real-robot latency model of `raps bench episode`: the paper's timing run (appendix A, "Real Robot
Timing Results": a randomly initialized agent on an xArm6, 5 primitives x 200 low-level actions against
500 raw end-effector steps, 16.49 s vs 0.51 s per episode, 32x) as a latency model with named parameters
(`RobotLatency`):

    per decision      = policy latency + round trip + image capture
    raw episode       = raw steps * (low-level actions per raw step * control period + per decision)
    primitive episode = decisions * (low-level actions per primitive * control period + per decision)

Every decision, raw or primitive, pays one policy forward, one command round trip and one camera
frame; a primitive's low-level actions then stream at the control period without any of the three (its
controller is closed on proprioception and runs beside the robot). `speedup` is the ratio raw / primitive
episode. The model is pure arithmetic, so the tests check it without a simulator.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

#: The paper's measured episode times on the xArm6 (appendix A), averaged over ten trajectories.
PAPER_RAW_EPISODE_S = 16.49
PAPER_PRIMITIVE_EPISODE_S = 0.51
#: Round trips (s) of the report's table.
ROUND_TRIPS_S = (0.0, 0.005, 0.020, 0.050, 0.100)


def _is_finite_number(value) -> bool:
    number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    return number and math.isfinite(value)


def _check_non_negative(name: str, value: float) -> None:
    if not (_is_finite_number(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def _check_positive(name: str, value: float) -> None:
    if not (_is_finite_number(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _check_count(name: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


@dataclass(frozen=True)
class EpisodeProtocol:
    """What one episode runs: its decisions and the low-level actions behind them."""

    #: Primitive decisions per episode (the primitive horizon).
    decisions: int
    #: Mean low-level actions one primitive runs (over the primitive mix of an episode).
    low_level_per_decision: float
    #: Raw decisions per episode (the raw horizon).
    raw_steps: int
    #: Low-level actions one raw step lasts (1: a raw step is one low-level action, as in the paper).
    low_level_per_raw_step: float = 1.0

    def __post_init__(self) -> None:
        _check_count("decisions", self.decisions)
        _check_count("raw_steps", self.raw_steps)
        _check_positive("low_level_per_decision", self.low_level_per_decision)
        _check_positive("low_level_per_raw_step", self.low_level_per_raw_step)

    @property
    def decision_limit(self) -> float:
        """The speedup as per-decision latency grows without bound: raw steps / decisions."""
        return self.raw_steps / self.decisions


#: The paper's protocol: 5 primitives x 200 low-level actions vs 500 raw steps of one low-level action.
PAPER_PROTOCOL = EpisodeProtocol(decisions=5, low_level_per_decision=200, raw_steps=500)


def calibrate(
    protocol: EpisodeProtocol, raw_episode_s: float, primitive_episode_s: float
) -> tuple[float, float]:
    """(control period, per-decision time) in seconds that give both measured episode times under the
    model: two equations, two unknowns."""
    _check_positive("raw_episode_s", raw_episode_s)
    _check_positive("primitive_episode_s", primitive_episode_s)
    per_raw_step = raw_episode_s / protocol.raw_steps
    per_primitive = primitive_episode_s / protocol.decisions
    spread = protocol.low_level_per_decision - protocol.low_level_per_raw_step
    if spread == 0:
        raise ValueError(
            "a primitive and a raw step run equally many low-level actions: times cannot be split"
        )
    control_period = (per_primitive - per_raw_step) / spread
    per_decision = per_raw_step - protocol.low_level_per_raw_step * control_period
    if control_period < 0 or per_decision < 0:
        raise ValueError(
            f"episode times {raw_episode_s} s (raw) and {primitive_episode_s} s (primitives) fit no "
            f"non-negative control period and per-decision time under {protocol}"
        )
    return control_period, per_decision


#: The appendix states no control rate; its two episode times fix the control period (0.35 ms per
#: low-level action) and the total per-decision time (32.6 ms) of the model.
PAPER_CONTROL_PERIOD_S, PAPER_PER_DECISION_S = calibrate(
    PAPER_PROTOCOL, PAPER_RAW_EPISODE_S, PAPER_PRIMITIVE_EPISODE_S
)


@dataclass(frozen=True)
class RobotLatency:
    """Real-robot timing parameters (seconds). Defaults: see `ASSUMPTIONS`."""

    #: Time one low-level action takes on the robot.
    control_period_s: float = PAPER_CONTROL_PERIOD_S
    #: Policy network forward per decision.
    policy_latency_s: float = 0.002
    #: Command / state round trip between the policy's computer and the arm controller per decision.
    round_trip_s: float = 0.010
    #: Getting one camera observation per decision.
    image_capture_s: float = 1.0 / 60.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            _check_non_negative(field.name, getattr(self, field.name))

    @property
    def per_decision_s(self) -> float:
        return self.policy_latency_s + self.round_trip_s + self.image_capture_s

    def replace(self, **changes: float) -> RobotLatency:
        return dataclasses.replace(self, **changes)


#: Where each default of `RobotLatency` comes from (printed with every report).
ASSUMPTIONS = {
    "control_period_s": (
        "from the paper: its appendix gives no xArm control rate, but its two episode times (16.49 s raw, "
        "0.51 s primitives) fix the control period and the per-decision time (32.6 ms) of this model"
    ),
    "policy_latency_s": (
        "assumed: the paper's 64x64 conv encoder forward measured 0.94 ms on one CPU thread here "
        "(docs/benchmarks.md, 2026-12-14), plus the recurrent model and actor heads, rounded up"
    ),
    "round_trip_s": (
        "assumed: one command and state exchange with the arm controller over a LAN, which answers "
        "within its next few control cycles; the table below varies it"
    ),
    "image_capture_s": (
        "assumed: the expected wait for the next frame of a 30 frames/s camera polled at a random phase "
        "(half a frame period); the paper does not say whether its timing agent used images"
    ),
}


def raw_episode_seconds(latency: RobotLatency, protocol: EpisodeProtocol) -> float:
    per_step = protocol.low_level_per_raw_step * latency.control_period_s + latency.per_decision_s
    return protocol.raw_steps * per_step


def primitive_episode_seconds(latency: RobotLatency, protocol: EpisodeProtocol) -> float:
    per_primitive = protocol.low_level_per_decision * latency.control_period_s + latency.per_decision_s
    return protocol.decisions * per_primitive


def speedup(latency: RobotLatency, protocol: EpisodeProtocol = PAPER_PROTOCOL) -> float:
    """Raw episode wall-clock / primitive episode wall-clock on a real robot."""
    primitive_s = primitive_episode_seconds(latency, protocol)
    if primitive_s == 0:
        raise ValueError("control_period_s and every per-decision latency are 0: episodes take no time")
    return raw_episode_seconds(latency, protocol) / primitive_s


def round_trip_for_speedup(
    target: float, latency: RobotLatency, protocol: EpisodeProtocol = PAPER_PROTOCOL
) -> float:
    """The round trip (s) at which `speedup` equals `target`, the other parameters of `latency` kept."""
    _check_positive("target", target)
    if target >= protocol.decision_limit:
        raise ValueError(
            f"target {target:g} must be below raw_steps / decisions = {protocol.decision_limit:g}, the "
            f"speedup's limit as the round trip grows"
        )
    c = latency.control_period_s
    # target = raw_steps (k c + d) / (decisions (L c + d)), solved for the per-decision time d.
    per_decision = (
        target * protocol.decisions * protocol.low_level_per_decision * c
        - protocol.raw_steps * protocol.low_level_per_raw_step * c
    ) / (protocol.raw_steps - target * protocol.decisions)
    round_trip = per_decision - latency.policy_latency_s - latency.image_capture_s
    if round_trip < 0:
        without = speedup(latency.replace(round_trip_s=0.0), protocol)
        raise ValueError(
            f"no round trip >= 0 gives speedup {target:g}: with a zero round trip it is already {without:.3g}"
        )
    return round_trip


@dataclass(frozen=True)
class Scenario:
    """One column of the report: a protocol timed with one set of robot parameters."""

    label: str
    protocol: EpisodeProtocol
    latency: RobotLatency


def speedup_table(scenarios: list[Scenario], round_trips_s: tuple[float, ...] = ROUND_TRIPS_S) -> list[str]:
    """Markdown table of the speedup of every scenario as the round trip varies."""
    lines = [
        "| round trip (ms) | " + " | ".join(s.label for s in scenarios) + " |",
        "|---" * (len(scenarios) + 1) + "|",
    ]
    for round_trip in round_trips_s:
        cells = [f"{speedup(s.latency.replace(round_trip_s=round_trip), s.protocol):.1f}x" for s in scenarios]
        lines.append(f"| {round_trip * 1e3:g} | " + " | ".join(cells) + " |")
    return lines


def scenarios(ours: EpisodeProtocol, low_level_step_s: float, latency: RobotLatency) -> list[Scenario]:
    """The report's three columns: the paper's protocol; this suite's step counts at the paper's robot
    timing (a raw step = one low-level action); this suite's step counts at the durations its simulation
    gives them (a low-level step of `low_level_step_s`, a raw step of its frame skip of them), which a
    real arm following the same motions would need too."""
    ours_one_action = dataclasses.replace(ours, low_level_per_raw_step=1.0)
    step_ms = low_level_step_s * 1e3
    return [
        Scenario(
            f"paper: {PAPER_PROTOCOL.decisions} x {PAPER_PROTOCOL.low_level_per_decision:g} vs "
            f"{PAPER_PROTOCOL.raw_steps}",
            PAPER_PROTOCOL,
            latency,
        ),
        Scenario(
            f"ours, paper's robot timing: {ours.decisions} x {ours.low_level_per_decision:g} vs "
            f"{ours.raw_steps}",
            ours_one_action,
            latency,
        ),
        Scenario(
            f"ours, simulated durations: {ours.decisions} x {ours.low_level_per_decision:g} x {step_ms:g} ms "
            f"vs {ours.raw_steps} x {ours.low_level_per_raw_step * step_ms:g} ms",
            ours,
            latency.replace(control_period_s=low_level_step_s),
        ),
    ]


def _parameter_lines(latency: RobotLatency) -> list[str]:
    default = RobotLatency()

    def source(name: str) -> str:
        return ASSUMPTIONS[name] if getattr(latency, name) == getattr(default, name) else "given"

    return [
        "- real-robot latency model (`raps.bench.latency.speedup`): per decision = policy + round trip + "
        "image capture; raw episode = raw steps x (low-level actions per raw step x control period + per "
        "decision); primitive episode = decisions x (low-level actions per primitive x control period + "
        "per decision); a primitive's low-level actions stream at the control period with no policy call, "
        "frame or round trip each (assumed: its controller runs beside the robot)",
        f"- control period {latency.control_period_s * 1e3:.3f} ms per low-level action: "
        f"{source('control_period_s')}",
        f"- policy latency {latency.policy_latency_s * 1e3:.1f} ms: {source('policy_latency_s')}",
        f"- image capture {latency.image_capture_s * 1e3:.1f} ms: {source('image_capture_s')}",
        f"- round trip {latency.round_trip_s * 1e3:.1f} ms: {source('round_trip_s')}",
    ]


def model_lines(
    ours: EpisodeProtocol, low_level_step_s: float, latency: RobotLatency | None = None
) -> list[str]:
    """The latency model's part of the report: parameters and their sources, the speedup for the paper's
    protocol and this suite's, the round trip that reproduces the paper's 32x, and the round-trip table."""
    latency = latency or RobotLatency()
    columns = scenarios(ours, low_level_step_s, latency)
    paper, ours_paper_robot, ours_sim = (speedup(s.latency, s.protocol) for s in columns)
    paper_ratio = PAPER_RAW_EPISODE_S / PAPER_PRIMITIVE_EPISODE_S
    needed = round_trip_for_speedup(paper_ratio, latency)
    no_latency = latency.replace(policy_latency_s=0.0, round_trip_s=0.0, image_capture_s=0.0)
    p = PAPER_PROTOCOL
    return [
        *_parameter_lines(latency),
        f"- ours: {ours.decisions} primitives x {ours.low_level_per_decision:g} low-level steps (mean over "
        f"the primitive set, uniform mix) vs {ours.raw_steps} raw steps of {ours.low_level_per_raw_step:g} "
        f"low-level steps; simulated low-level step {low_level_step_s * 1e3:g} ms",
        f"- the paper's control period makes a {p.low_level_per_decision:g}-action primitive last "
        f"{p.low_level_per_decision * latency.control_period_s * 1e3:.0f} ms; this suite's simulated "
        f"primitives move the arm for {ours.low_level_per_decision * low_level_step_s:.2f} s on average, the "
        f"time a real arm making the same motions would need too (third column)",
        f"- paper protocol with these parameters: raw {raw_episode_seconds(latency, p):.2f} s, primitives "
        f"{primitive_episode_seconds(latency, p):.2f} s per episode (paper: {PAPER_RAW_EPISODE_S} s, "
        f"{PAPER_PRIMITIVE_EPISODE_S} s)",
        f"- speedup with these parameters: paper protocol **{paper:.1f}x** (paper: {paper_ratio:.1f}x, "
        f"reported as 32x); ours at the paper's robot timing **{ours_paper_robot:.1f}x**; ours at simulated "
        f"durations **{ours_sim:.1f}x**",
        f"- round trip that gives the paper's {paper_ratio:.1f}x under its protocol (other parameters as "
        f"above): **{needed * 1e3:.2f} ms**, per decision "
        f"{(needed + latency.policy_latency_s + latency.image_capture_s) * 1e3:.2f} ms in all",
        f"- limits, paper protocol: all latencies 0 gives {speedup(no_latency, p):.2f}x ({p.raw_steps} / "
        f"({p.decisions} x {p.low_level_per_decision:g})); a round trip growing without bound gives raw "
        f"steps / decisions = {p.decision_limit:g}x",
        "",
        *speedup_table(columns),
    ]
