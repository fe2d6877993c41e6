"""Typed, validated configuration of every scene.

Every open choice of the paper is a field here, with the default of
REPRODUCIBILITY.md (decision IDs D4, D6, D7, D16-D20 are cited per field).
Configs are frozen pydantic dataclasses, validated as ``agents.config`` says of its own.
Build variants with ``dataclasses.replace`` or ``from_dict``.
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import field
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    StrictBool,
    TypeAdapter,
    WrapValidator,
)
from pydantic.dataclasses import dataclass

Integrator = Literal["openai", "farama"]
Arena = Literal["walls", "open"]
HiddenRule = Literal["symmetric", "outside_only"]
Credit = Literal["individual", "shared"]
MutationMode = Literal["once", "cumulative", "random"]
ArenaScaling = Literal["walls_only", "layout", "uniform"]
BoundaryPenalty = Literal["open_only", "always", "never"]
Eq11Targets = Literal["all", "red"]
BODY_SIZES = (
    "detector_radius",
    "detector_max_speed",
    "interferer_radius",
    "interferer_max_speed",
    "obstacle_radius",
    "hidden_radius",
)
"""The radii and speeds of SceneConfig (D20), which D26's ``uniform`` scaling multiplies."""


def _plain_int(value: Any) -> Any:
    """numpy integers are accepted as counts and stored as ``int`` (JSON and hashes)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool | int):
        return int(value)
    return value


def _keep_int(value: Any, as_float: Any) -> Any:
    """An int given for a real is checked as a real but kept as given: the resolved config
    is hashed, and runs written before these classes were pydantic's kept their ints."""
    checked = as_float(value)
    return value if type(value) is int else checked


# Strict scalars: no bool or string for a number, no 2.5 for a count.
Real = Annotated[float, Strict(), Field(allow_inf_nan=False), WrapValidator(_keep_int)]
Positive = Annotated[Real, Field(gt=0)]
NonNegative = Annotated[Real, Field(ge=0)]
Count = Annotated[int, BeforeValidator(_plain_int), Strict(), Field(ge=0)]
PositiveCount = Annotated[Count, Field(ge=1)]

CONFIG = ConfigDict(extra="forbid", use_attribute_docstrings=True)


class _FromDict:
    """Plain-data round trip; unknown fields are named instead of silently dropped."""

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        return TypeAdapter(cls).validate_python(data)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True, config=CONFIG)
class PhysicsConfig(_FromDict):
    """The particle world's constants (openai MPE `core.py`)."""

    dt: Positive = 0.1
    """Integration time step."""
    damping: Annotated[Positive, Field(lt=1)] = 0.25
    """Fraction of velocity lost per step."""
    contact_force: Positive = 100.0
    """Stiffness of the soft contact force."""
    contact_margin: Positive = 1e-3
    """Softness ``k`` of the contact penetration ``k * logaddexp(0, -(d - r) / k)``."""
    integrator: Integrator = "openai"
    """``openai``: v is damped and pushed, then p += v_new * dt (the MPE PARL ran on);
    ``farama``: p += v_old * dt first, as PettingZoo >= 1.23 and mpe2 do."""
    action_sign: Integrator | None = None
    """Continuous action to force: ``openai`` u = (a1 - a2, a3 - a4); ``farama``
    u = (a2 - a1, a4 - a3) as mpe2 does. ``None`` follows ``integrator``."""

    @property
    def sign(self) -> str:
        return self.action_sign or self.integrator


@dataclass(frozen=True, config=CONFIG)
class MutationConfig(_FromDict):
    """D19: how a purple (mutable) interference agent changes when detected."""

    enabled: StrictBool = True
    """Off reproduces tracking experiment 1 (no mutation)."""
    growth: Annotated[Real, Field(ge=1)] = 2.0
    """Radius multiplier on detection (D19 default x2)."""
    mode: MutationMode = "once"
    """``once``: grow on the first detection only and keep the size to the episode's end;
    ``cumulative``: grow on every step with a detection, up to ``max_radius``;
    ``random``: on the first detection grow by a factor drawn from U(1, growth)."""
    max_radius: Positive = 0.3
    """Upper bound of the radius in ``cumulative`` mode."""


@dataclass(frozen=True, config=CONFIG)
class SceneConfig(_FromDict):
    """Fields shared by the paper's prediction and tracking scenes (Sections 4.2, 4.3)."""

    n_detectors: PositiveCount = 4
    """Blue detection agents."""
    n_interferers: Count = 4
    """Red interference agents."""
    n_mutable: Count = 0
    """Purple mutable interference agents."""
    n_obstacles: Count = 2
    """Black obstacle areas (collide, immovable)."""
    n_hidden: Annotated[Count, Field(le=63)] = 2
    """Gray hidden areas (no collision; mask positions, D17)."""
    max_cycles: PositiveCount = 25
    """Steps per episode (D4: PARL's 25)."""
    accel: Positive = 4.0
    """Acceleration of every agent (D6: Fig. 6 uses 4 for both teams)."""
    accel_detector: Positive | None = None
    """Per-team override of ``accel`` for detectors (D6 alternative)."""
    accel_interference: Positive | None = None
    """Per-team override of ``accel`` for red and purple agents (D6 alternative)."""
    accel_range: tuple[Positive, Positive] | None = None
    """If set, every agent's acceleration is drawn per world and episode from U(lo, hi)
    (D6 alternative, Table 3's 3.5-4.5)."""
    arena: Arena = "walls"
    """D7: ``walls`` clamps positions to the square and zeroes outward velocity;
    ``open`` is MPE's unbounded plane, with simple_tag's boundary penalty for targets."""
    half_extent: Positive = 1.0
    """Half-width of the arena (D7: MPE coordinates [-1, 1]^2)."""
    arena_scaling: ArenaScaling = "walls_only"
    """D26: what follows ``half_extent``. ``walls_only``: the walls and the agents' spawn
    range (``red_box`` and ``landmark_range`` are absolute); ``layout``: also the red box,
    the landmark range and the boundary-penalty onset, which are then given in MPE's
    [-1, 1]^2 units and multiplied by ``half_extent`` (agents keep MPE's sizes and
    speeds: the paper's "1 x 1 scene" with MPE-sized agents); ``uniform``: the layout and
    every radius, speed, acceleration and the contact margin, an exact similarity of the
    ``half_extent = 1`` scene (contacts unchanged, distance terms scaled)."""
    target_boundary_penalty: BoundaryPenalty = "open_only"
    """D27: simple_tag's boundary penalty for targets. ``open_only``: only in the open
    arena (D7); ``always``: also behind walls; ``never``. Its onset (0.9) follows the
    arena under ``arena_scaling`` ``layout`` and ``uniform``."""
    eq11_targets: Eq11Targets = "all"
    """D28: the targets in Eq. 11's distance sum. ``all``: red and purple agents; ``red``:
    red agents only (purple agents are not "interference agents" of Eq. 11; they keep
    their own Eq. 12 reward and the collision bonus)."""
    red_box: Positive | None = None
    """D18: half-width of the red dashed box confining red agents; ``None`` = no box."""
    collision_bonus: NonNegative = 10.0
    """D16: +bonus to a detector per target it touches, -bonus to the target."""
    collision_credit: Credit = "individual"
    """D13/D16: ``individual`` (each agent its own contacts) or ``shared`` (every detector
    gets the bonus for every detector-target contact, as simple_tag)."""
    hidden_rule: HiddenRule = "symmetric"
    """D17: ``symmetric`` (simple_world_comm forests) or ``outside_only`` (agents outside
    an area cannot see in; agents inside see out)."""
    detector_radius: Positive = 0.075
    """D20."""
    detector_max_speed: Positive = 1.0
    """D20."""
    interferer_radius: Positive = 0.05
    """D20 (red and purple agents)."""
    interferer_max_speed: Positive = 1.3
    """D20 (red and purple agents)."""
    obstacle_radius: Positive = 0.2
    """D20."""
    hidden_radius: Positive = 0.3
    """D20."""
    landmark_range: Positive = 0.9
    """D20: obstacles and hidden areas are placed U(-range, range)^2 per reset."""
    continuous_actions: StrictBool = True
    """``Box(0, 1, (5,))`` actions (the Gumbel sample is the force); else ``Discrete(5)``."""
    mutation: MutationConfig = field(default_factory=MutationConfig)
    """D19 (tracking only)."""
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    """World constants and integrator."""

    scenario: ClassVar[str] = "scene"

    def __post_init__(self) -> None:
        if self.n_interferers + self.n_mutable < 1:
            raise ValueError("n_interferers + n_mutable must be >= 1 (the detectors need a target)")
        if self.accel_range is not None and self.accel_range[0] > self.accel_range[1]:
            raise ValueError(f"accel_range must satisfy lo <= hi, got {self.accel_range!r}")
        if self.red_box is not None:
            box = self.red_box * self.layout_scale
            if box >= self.half_extent:
                raise ValueError(
                    f"red_box ({self.red_box}, {box} in the arena's units) must be smaller "
                    f"than half_extent ({self.half_extent}) so detectors can spawn outside it"
                )
        # landmarks are placed U(-range, range)^2 per reset: behind walls their centres must
        # lie inside them (agents spawn in [-half_extent, half_extent]^2, the red box inside)
        limit = self.half_extent / self.layout_scale  # landmark_range's units (D26)
        if self.arena == "walls" and self.landmark_range > limit:
            units = (
                ""
                if self.arena_scaling == "walls_only"
                else f", {self.landmark_range * self.layout_scale} in the arena's units under "
                f"arena_scaling={self.arena_scaling!r}"
            )
            raise ValueError(
                f"landmark_range ({self.landmark_range}{units}) must lie in (0, {limit}] "
                f"with arena='walls' and half_extent {self.half_extent}: obstacles and hidden "
                "areas are placed U(-landmark_range, landmark_range)^2 and would start outside "
                "the walls (arena='open' has no walls)"
            )
        m = self.mutation
        if m.mode == "cumulative" and m.max_radius < self.interferer_radius:
            raise ValueError(
                f"mutation.max_radius ({m.max_radius}) must be >= interferer_radius "
                f"({self.interferer_radius}): cumulative growth would shrink the agents"
            )

    # Fields added after runs were committed: a run whose config leaves them at these
    # defaults keeps the config hash it had before they existed (reproduce/run/config.py).
    added_defaults: ClassVar[dict[str, Any]] = {
        "arena_scaling": "walls_only",
        "target_boundary_penalty": "open_only",
        "eq11_targets": "all",
    }

    @property
    def layout_scale(self) -> float:
        """D26: the factor on the red box, landmark range and penalty onset."""
        return 1.0 if self.arena_scaling == "walls_only" else self.half_extent

    def absolute(self) -> SceneConfig:
        """The same scene with D26 resolved: every length, speed and acceleration in the
        arena's own units and ``arena_scaling = walls_only`` (what the core simulates)."""
        if self.arena_scaling == "walls_only":
            return self
        s = self.half_extent
        kw: dict[str, Any] = {
            "arena_scaling": "walls_only",
            "red_box": None if self.red_box is None else self.red_box * s,
            "landmark_range": self.landmark_range * s,
        }
        if self.arena_scaling == "uniform":
            kw.update({name: getattr(self, name) * s for name in ("accel", *BODY_SIZES)})
            for name in ("accel_detector", "accel_interference"):
                if getattr(self, name) is not None:
                    kw[name] = getattr(self, name) * s
            if self.accel_range is not None:
                kw["accel_range"] = (self.accel_range[0] * s, self.accel_range[1] * s)
            kw["mutation"] = dataclasses.replace(
                self.mutation, max_radius=self.mutation.max_radius * s
            )
            kw["physics"] = dataclasses.replace(
                self.physics, contact_margin=self.physics.contact_margin * s
            )
        return dataclasses.replace(self, **kw)


@dataclass(frozen=True, config=CONFIG)
class PredictionConfig(SceneConfig):
    """Section 4.2: 4 detectors, 4 red agents confined to the red box (D18)."""

    red_box: Positive | None = 0.5
    """D18: red agents are confined to [-0.5, 0.5]^2; blue agents spawn outside it."""

    scenario: ClassVar[str] = "prediction"


@dataclass(frozen=True, config=CONFIG)
class TrackingConfig(SceneConfig):
    """Section 4.3: 4 detectors, 1 red and 2 purple mutable agents, no red box."""

    n_interferers: Count = 1
    """Red interference agents."""
    n_mutable: Count = 2
    """Purple mutable interference agents (D19)."""

    scenario: ClassVar[str] = "tracking"


@dataclass(frozen=True, config=CONFIG)
class SimpleTagConfig(_FromDict):
    """openai / mpe2 ``simple_tag`` constants, on our core (parity and benchmarks)."""

    num_good: PositiveCount = 1
    num_adversaries: PositiveCount = 3
    num_obstacles: Count = 2
    max_cycles: PositiveCount = 25
    continuous_actions: StrictBool = True
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)

    scenario: ClassVar[str] = "simple_tag"


@dataclass(frozen=True, config=CONFIG)
class WorldCommConfig(_FromDict):
    """openai / mpe2 ``simple_world_comm`` constants (leader with a 4-dim broadcast)."""

    num_good: PositiveCount = 2
    num_adversaries: PositiveCount = 4
    num_obstacles: Count = 1
    num_food: PositiveCount = 2
    """At least 1: the good agents' reward needs food."""
    num_forests: Count = 2
    max_cycles: PositiveCount = 25
    continuous_actions: StrictBool = True
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)

    scenario: ClassVar[str] = "simple_world_comm"


CONFIGS: dict[str, type] = {
    "prediction": PredictionConfig,
    "tracking": TrackingConfig,
    "simple_tag": SimpleTagConfig,
    "simple_world_comm": WorldCommConfig,
}


def make_config(scenario: str, overrides: dict[str, Any] | None = None):
    """The default config of ``scenario`` with ``overrides`` (unknown keys rejected)."""
    if scenario not in CONFIGS:
        raise ValueError(f"scenario must be one of {tuple(CONFIGS)}, got {scenario!r}")
    return CONFIGS[scenario].from_dict(dict(overrides or {}))
