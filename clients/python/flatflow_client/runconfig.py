"""The run configuration file (``flatflow config --out RUN.toml``; every bag stores one) and
the run's facts every receiver checks messages against.

The Rust side: ``RunConfig`` in ``crates/core/src/config.rs``, ``run_facts`` in
``services/common/src/lib.rs``; the trajectory's duration is the sum of the flown segment
times (``flight_plan`` in ``crates/core/src/trajectory.rs``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .plausible import RunFacts


class ConfigError(ValueError):
    """A run file this client cannot use; the message names the key."""


def round_half_away(x: float) -> int:
    """Rust's ``f64::round``: halves away from zero (Python's ``round`` rounds them to even)."""
    t = math.trunc(x)
    return int(t + math.copysign(1.0, x)) if abs(x - t) >= 0.5 else int(t)


@dataclass(frozen=True)
class PdGains:
    """PD gains (``PdGains`` in config.rs; defaults the paper's, used when the run file has
    no ``[controller.pd]`` table, as serde's default does)."""

    kp_xy: float = 1.0
    kd_xy: float = 8.0
    kp_z: float = 10.0
    kp_yaw: float = 10.0


def _get(table: dict[str, Any], path: str) -> Any:
    node: Any = table
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(f"run file has no {path}")
        node = node[part]
    return node


def _number(table: dict[str, Any], path: str) -> float:
    v = _get(table, path)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{path} = {v!r}: must be a finite number")
    return float(v)


class RunConfig:
    """The parts of a run file a service outside Rust needs: the controller, the rates, the
    trajectory's duration; :attr:`raw` holds the whole file."""

    def __init__(self, raw: dict[str, Any], source: str = "run file") -> None:
        self.raw = raw
        self.source = source
        self.controller_kind: str = str(_get(raw, "controller.kind"))
        self.rate_hz = _number(raw, "controller.rate_hz")
        self.measurement_hz = _number(raw, "vehicle.measurement_hz")
        self.settle_s = _number(raw, "settle_s")
        if not self.rate_hz > 0 or not self.measurement_hz >= self.rate_hz:
            raise ConfigError("controller.rate_hz must be in (0, vehicle.measurement_hz]")
        pd = raw.get("controller", {}).get("pd")
        if pd is None:
            self.pd = PdGains()
        else:
            self.pd = PdGains(**{k: _number(raw, f"controller.pd.{k}") for k in ("kp_xy", "kd_xy", "kp_z", "kp_yaw")})
        self.fmpc_horizon = int(raw.get("controller", {}).get("fmpc", {}).get("horizon", 0))
        self.trajectory_s = trajectory_duration(raw)

    @classmethod
    def load(cls, path: str | Path) -> "RunConfig":
        p = Path(path)
        try:
            raw = tomllib.loads(p.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise ConfigError(f"{p}: {e}") from e
        return cls(raw, str(p))

    def window_len(self) -> int:
        """Reference points per tick the controller needs (``window_len`` in the controller
        service): 1 for PD, horizon + 1 for FMPC."""
        return 1 if self.controller_kind == "pd" else self.fmpc_horizon + 1

    def measurement_ns(self) -> int:
        return round_half_away(1e9 / self.measurement_hz)

    def measurements_per_tick(self) -> int:
        return round_half_away(self.measurement_hz / self.rate_hz)

    def run_ticks(self) -> int:
        """Control ticks of the flight: ceil((trajectory + settle) * rate)."""
        return int(math.ceil((self.trajectory_s + self.settle_s) * self.rate_hz))

    def facts(self) -> RunFacts:
        """What every receiver of this run checks messages against (``run_facts``)."""
        return RunFacts(
            tick_ns=self.measurement_ns() * self.measurements_per_tick(),
            measurement_ns=self.measurement_ns(),
            ticks=self.run_ticks(),
            window_len=self.window_len(),
            window_dt_s=1.0 / self.rate_hz,
        )


def trajectory_duration(raw: dict[str, Any]) -> float:
    """Seconds of the flown trajectory: its segment times in flight order (closed: ``loops``
    times round, reversed: each segment's time taken from its far end), each times
    ``time_scale``, added up from 0 in that order (``flight_plan``, ``Trajectory::duration_s``)."""
    spec = _get(raw, "trajectory")
    opts = raw.get("trajectory_options", {})
    n = len(_get(raw, "trajectory.waypoints_m"))
    times = [float(t) for t in _get(raw, "trajectory.segment_times_s")]
    closed = bool(spec.get("closed", False))
    loops = int(opts["loops"] if opts.get("loops") is not None else spec.get("loops", 1))
    reverse = bool(opts.get("reverse", False))
    scale = float(opts.get("time_scale", 1.0))
    if closed:
        order = [(n - i % n) % n if reverse else i % n for i in range(loops * n)] + [0]
    else:
        order = list(range(n))[::-1] if reverse else list(range(n))
    if len(times) < (n if closed else n - 1):
        raise ConfigError("trajectory.segment_times_s: one per segment needed")
    total = 0.0
    for a, b in zip(order, order[1:]):
        total += times[b if reverse else a] * scale
    return total
