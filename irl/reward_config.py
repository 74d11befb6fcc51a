"""The reward terms' constants (SI units): one `RewardConfig` per run, held in its `girl.json`.

Every term of `irl.reward_terms` reads its constants from here, so a run records them once.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from sumo_net.dynamics import G
from sumo_net.errors import InputError, check_known_keys
from sumo_net.trajectory import REACH_DECELERATION


@dataclass(frozen=True)
class RewardConfig:
    """The reward features' constants, SI units (a run's config holds them; `from_dict`/`as_dict`).

    ϕ1's σ is per dimension (docs/departures.md: we depart from the paper's single σ: sigma_v == sigma_d
    is it).
    """

    d_star: float = 2.0
    """d*, ideal distance (m) to the stop line at rest: μ's second component (stop 2 m before it;
    `[girl] constants = "demos"`: the mean stop distance of the good stopped demonstrations,
    `irl.demo_constants`)."""
    v_star: float = 0.0
    """v*, ideal speed (m/s) at the stop: μ's first component."""
    sigma_v: float = 2.0
    """σ of ϕ1 along the speed (m/s); 2 m/s (7 km/h) so that coming to rest scores, crawling does not."""
    sigma_d: float = 10.0
    """σ of ϕ1 along d_stop (m); 10 m keeps the optimum at d* (50 m moves it ~20 m short) and,
    unlike 5 m, grades stops up to ~25 m short (15 m short: ϕ1 = −0.57, not −0.97) instead of ≈ failing.
    """
    comfort_g: float = 0.5
    """Comfort limit of the paper's ϕ3 as a share of g (the paper's 0.5 g)."""
    g: float = G
    """Gravitational acceleration (m/s²)."""
    speed_exponent: float = 8.0
    """Exponent p of the `smooth` speed term −(v/v_lim)^p. 8, not IDM's free-road δ = 4: the exact
    optimum of GIRL's ω under p = 4 holds a start above the limit (16 % over from 70 km/h), under p = 8
    it settles to the limit in 3 s like the demonstrator (`bench/reward_optimum.md`)."""
    comfortable_decel: float = REACH_DECELERATION
    """b_c (m/s²), the deceleration the `anticipation`, `stop_demand` and `hard_braking` terms count as
    comfortable: the fair start's `REACH_DECELERATION`, 2.5 m/s², the `decel` SUMO's normal driver plans
    its braking with (`sumo_net/build.py`, the middle of its 2.1–2.9 draw), so a driver who brakes as
    the demonstrator does hardly touches their hinges. It is the demonstrator's own parameter: for a
    human it would have to be measured (`[girl] constants = "demos"` does: `irl.demo_constants`)."""
    cruise_share: float = 1.0
    """k, the share of the limit the demonstrator cruises at: the overspeed and anticipation hinges
    bound v by k·v_lim (and the next limit by k·v_lim_next), so a driver who holds k·v_lim as the
    demonstrator does pays nothing. 1.0, the limit itself (the rule the map states), unless measured
    from the demonstrations (`irl.demo_constants`: the median cruise/limit)."""
    stop_headway: float = 0.9
    """τ (s), the time headway of the approach to the stop: `stop_headway_linear` bounds v by the speed
    v_h = −b_c τ + √((b_c τ + v_r)² + 2 b_c (d_stop − d*)₊) from which the car brakes softly to rest at
    d* (on it a = b_c v/(v + b_c τ): b_c while fast, the last creep v ≈ (d_stop − d*)/τ). 0.9 s: SUMO's
    normal driver's as `[girl] constants = "demos"` measures it (`irl.demo_constants.stop_headway`,
    0.83–0.86 s on its training demonstrations of bench/reward_test_roads.py, seeds 0–2), not its IDM
    `tau` 1.2 s (IDM's T is a headway to a car ahead; toward the stop line it shapes the creep)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise InputError(f"reward config {f.name} must be a finite number, got {value!r}")
        positive = (
            "sigma_v", "sigma_d", "comfort_g", "g", "speed_exponent", "comfortable_decel",
            "cruise_share",
        )  # fmt: skip
        if self.stop_headway < 0.0:
            raise InputError(f"reward config stop_headway must be ≥ 0, got {self.stop_headway}")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise InputError(f"reward config {name} must be positive, got {getattr(self, name)}")

    def as_dict(self) -> dict[str, float]:
        """The constants as a plain dict (for JSON/TOML configs and run records)."""
        return asdict(self)

    @staticmethod
    def from_dict(values: Mapping[str, Any]) -> RewardConfig:
        """A config from a mapping of field names; missing fields keep their defaults.

        Raises `InputError` (a ValueError) naming an unknown key and the known ones, or a bad value.
        """
        check_known_keys(values, [f.name for f in fields(RewardConfig)], "reward config key(s)")
        return RewardConfig(**values)

    @staticmethod
    def from_file(path: str | Path) -> RewardConfig:
        """A config from a JSON (`.json`) or TOML (`.toml`) file holding one flat table of fields."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as error:
            raise InputError(f"{path}: cannot read ({error.strerror})") from None
        try:
            values = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
        except (json.JSONDecodeError, tomllib.TOMLDecodeError) as error:
            raise InputError(f"{path}: malformed {path.suffix[1:] or 'JSON'} ({error})") from None
        if not isinstance(values, dict):
            raise InputError(f"{path}: expected a table of reward config fields")
        try:
            return RewardConfig.from_dict(values)
        except InputError as error:
            raise InputError(f"{path}: {error}") from None


DEFAULT_REWARD_CONFIG = RewardConfig()
