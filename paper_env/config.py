"""Typed, validated configuration of every scene.

Every open choice of the paper is a field here, with the default of
REPRODUCIBILITY.md (decision IDs D4, D6, D7, D16-D20 are cited per field).
Configs are frozen; build variants with ``dataclasses.replace`` or ``from_dict``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, ClassVar

INTEGRATORS = ("openai", "farama")
ARENAS = ("walls", "open")
HIDDEN_RULES = ("symmetric", "outside_only")
CREDITS = ("individual", "shared")
MUTATION_MODES = ("once", "cumulative", "random")
ARENA_SCALINGS = ("walls_only", "layout", "uniform")
BOUNDARY_PENALTIES = ("open_only", "always", "never")
EQ11_TARGETS = ("all", "red")
BODY_SIZES = (
    "detector_radius",
    "detector_max_speed",
    "interferer_radius",
    "interferer_max_speed",
    "obstacle_radius",
    "hidden_radius",
)
"""The radii and speeds of SceneConfig (D20), which D26's ``uniform`` scaling multiplies."""


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _positive(name: str, value: Any, *, allow_zero: bool = False) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")


def _count(name: str, value: Any, minimum: int, maximum: int | None = None) -> None:
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if not ok or value < minimum or (maximum is not None and value > maximum):
        bound = f"in [{minimum}, {maximum}]" if maximum is not None else f">= {minimum}"
        raise ValueError(f"{name} must be an integer {bound}, got {value!r}")


def _flag(name: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be a bool (true or false), got {value!r}")


def _plain_ints(obj: Any) -> None:
    """numpy integers are accepted as counts and stored as ``int`` (JSON and hashes)."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, numbers.Integral) and not isinstance(v, bool | int):
            object.__setattr__(obj, f.name, int(v))


def _physics(value: Any) -> None:
    if not isinstance(value, PhysicsConfig):
        raise ValueError(
            "physics must be a mapping of PhysicsConfig fields (e.g. "
            f'{{"integrator": "farama"}}), got {value!r}'
        )


class _FromDict:
    """``from_dict`` that names unknown fields instead of silently dropping them."""

    _nested: ClassVar[dict[str, type]] = {}

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        if not isinstance(data, dict):
            raise ValueError(f"{cls.__name__} expects a mapping, got {type(data).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(
                f"unknown {cls.__name__} field(s) {unknown}; allowed fields: {sorted(names)}"
            )
        kwargs = dict(data)
        for key, sub in cls._nested.items():
            if key in kwargs and isinstance(kwargs[key], dict):
                kwargs[key] = sub.from_dict(kwargs[key])
        for key, value in kwargs.items():
            if isinstance(value, list):
                kwargs[key] = tuple(value)
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class PhysicsConfig(_FromDict):
    """The particle world's constants (openai MPE `core.py`)."""

    dt: float = 0.1
    """Integration time step."""
    damping: float = 0.25
    """Fraction of velocity lost per step."""
    contact_force: float = 100.0
    """Stiffness of the soft contact force."""
    contact_margin: float = 1e-3
    """Softness ``k`` of the contact penetration ``k * logaddexp(0, -(d - r) / k)``."""
    integrator: str = "openai"
    """``openai``: v is damped and pushed, then p += v_new * dt (the MPE PARL ran on);
    ``farama``: p += v_old * dt first, as PettingZoo >= 1.23 and mpe2 do."""
    action_sign: str | None = None
    """Continuous action to force: ``openai`` u = (a1 - a2, a3 - a4); ``farama``
    u = (a2 - a1, a4 - a3) as mpe2 does. ``None`` follows ``integrator``."""

    def __post_init__(self) -> None:
        for name in ("dt", "damping", "contact_force", "contact_margin"):
            _positive(f"physics.{name}", getattr(self, name))
        if self.damping >= 1:
            raise ValueError(f"physics.damping must be < 1, got {self.damping!r}")
        _choice("physics.integrator", self.integrator, INTEGRATORS)
        if self.action_sign is not None:
            _choice("physics.action_sign", self.action_sign, INTEGRATORS)

    @property
    def sign(self) -> str:
        return self.action_sign or self.integrator


@dataclass(frozen=True)
class MutationConfig(_FromDict):
    """D19: how a purple (mutable) interference agent changes when detected."""

    enabled: bool = True
    """Off reproduces tracking experiment 1 (no mutation)."""
    growth: float = 2.0
    """Radius multiplier on detection (D19 default x2)."""
    mode: str = "once"
    """``once``: grow on the first detection only and keep the size to the episode's end;
    ``cumulative``: grow on every step with a detection, up to ``max_radius``;
    ``random``: on the first detection grow by a factor drawn from U(1, growth)."""
    max_radius: float = 0.3
    """Upper bound of the radius in ``cumulative`` mode."""

    def __post_init__(self) -> None:
        _flag("mutation.enabled", self.enabled)
        _positive("mutation.growth", self.growth)
        if self.growth < 1:
            raise ValueError(f"mutation.growth must be >= 1, got {self.growth!r}")
        _choice("mutation.mode", self.mode, MUTATION_MODES)
        _positive("mutation.max_radius", self.max_radius)


@dataclass(frozen=True)
class SceneConfig(_FromDict):
    """Fields shared by the paper's prediction and tracking scenes (Sections 4.2, 4.3)."""

    _nested: ClassVar[dict[str, type]] = {"physics": PhysicsConfig, "mutation": MutationConfig}

    n_detectors: int = 4
    """Blue detection agents."""
    n_interferers: int = 4
    """Red interference agents."""
    n_mutable: int = 0
    """Purple mutable interference agents."""
    n_obstacles: int = 2
    """Black obstacle areas (collide, immovable)."""
    n_hidden: int = 2
    """Gray hidden areas (no collision; mask positions, D17)."""
    max_cycles: int = 25
    """Steps per episode (D4: PARL's 25)."""
    accel: float = 4.0
    """Acceleration of every agent (D6: Fig. 6 uses 4 for both teams)."""
    accel_detector: float | None = None
    """Per-team override of ``accel`` for detectors (D6 alternative)."""
    accel_interference: float | None = None
    """Per-team override of ``accel`` for red and purple agents (D6 alternative)."""
    accel_range: tuple[float, float] | None = None
    """If set, every agent's acceleration is drawn per world and episode from U(lo, hi)
    (D6 alternative, Table 3's 3.5-4.5)."""
    arena: str = "walls"
    """D7: ``walls`` clamps positions to the square and zeroes outward velocity;
    ``open`` is MPE's unbounded plane, with simple_tag's boundary penalty for targets."""
    half_extent: float = 1.0
    """Half-width of the arena (D7: MPE coordinates [-1, 1]^2)."""
    arena_scaling: str = "walls_only"
    """D26: what follows ``half_extent``. ``walls_only``: the walls and the agents' spawn
    range (``red_box`` and ``landmark_range`` are absolute); ``layout``: also the red box,
    the landmark range and the boundary-penalty onset, which are then given in MPE's
    [-1, 1]^2 units and multiplied by ``half_extent`` (agents keep MPE's sizes and
    speeds: the paper's "1 x 1 scene" with MPE-sized agents); ``uniform``: the layout and
    every radius, speed, acceleration and the contact margin, an exact similarity of the
    ``half_extent = 1`` scene (contacts unchanged, distance terms scaled)."""
    target_boundary_penalty: str = "open_only"
    """D27: simple_tag's boundary penalty for targets. ``open_only``: only in the open
    arena (D7); ``always``: also behind walls; ``never``. Its onset (0.9) follows the
    arena under ``arena_scaling`` ``layout`` and ``uniform``."""
    eq11_targets: str = "all"
    """D28: the targets in Eq. 11's distance sum. ``all``: red and purple agents; ``red``:
    red agents only (purple agents are not "interference agents" of Eq. 11; they keep
    their own Eq. 12 reward and the collision bonus)."""
    red_box: float | None = None
    """D18: half-width of the red dashed box confining red agents; ``None`` = no box."""
    collision_bonus: float = 10.0
    """D16: +bonus to a detector per target it touches, -bonus to the target."""
    collision_credit: str = "individual"
    """D13/D16: ``individual`` (each agent its own contacts) or ``shared`` (every detector
    gets the bonus for every detector-target contact, as simple_tag)."""
    hidden_rule: str = "symmetric"
    """D17: ``symmetric`` (simple_world_comm forests) or ``outside_only`` (agents outside
    an area cannot see in; agents inside see out)."""
    detector_radius: float = 0.075
    """D20."""
    detector_max_speed: float = 1.0
    """D20."""
    interferer_radius: float = 0.05
    """D20 (red and purple agents)."""
    interferer_max_speed: float = 1.3
    """D20 (red and purple agents)."""
    obstacle_radius: float = 0.2
    """D20."""
    hidden_radius: float = 0.3
    """D20."""
    landmark_range: float = 0.9
    """D20: obstacles and hidden areas are placed U(-range, range)^2 per reset."""
    continuous_actions: bool = True
    """``Box(0, 1, (5,))`` actions (the Gumbel sample is the force); else ``Discrete(5)``."""
    mutation: MutationConfig = field(default_factory=MutationConfig)
    """D19 (tracking only)."""
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    """World constants and integrator."""

    scenario: ClassVar[str] = "scene"

    def __post_init__(self) -> None:
        _count("n_detectors", self.n_detectors, 1)
        _count("n_interferers", self.n_interferers, 0)
        _count("n_mutable", self.n_mutable, 0)
        if self.n_interferers + self.n_mutable < 1:
            raise ValueError("n_interferers + n_mutable must be >= 1 (the detectors need a target)")
        _count("n_obstacles", self.n_obstacles, 0)
        # visibility packs each agent's hidden areas into a 64-bit mask (scenarios/base.py)
        _count("n_hidden", self.n_hidden, 0, 63)
        _count("max_cycles", self.max_cycles, 1)
        _positive("accel", self.accel)
        for name in ("accel_detector", "accel_interference"):
            if getattr(self, name) is not None:
                _positive(name, getattr(self, name))
        if self.accel_range is not None:
            rng = self.accel_range
            pair = isinstance(rng, tuple | list) and len(rng) == 2
            if not pair or not all(
                isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)
                for v in rng
            ):
                raise ValueError(
                    f"accel_range must be (lo, hi) of finite numbers or None, got {rng!r}"
                )
            if not 0 < rng[0] <= rng[1]:
                raise ValueError(f"accel_range must satisfy 0 < lo <= hi, got {rng!r}")
        _choice("arena", self.arena, ARENAS)
        _positive("half_extent", self.half_extent)
        _choice("arena_scaling", self.arena_scaling, ARENA_SCALINGS)
        _choice("target_boundary_penalty", self.target_boundary_penalty, BOUNDARY_PENALTIES)
        _choice("eq11_targets", self.eq11_targets, EQ11_TARGETS)
        if self.red_box is not None:
            _positive("red_box", self.red_box)
            box = self.red_box * self.layout_scale
            if box >= self.half_extent:
                raise ValueError(
                    f"red_box ({self.red_box}, {box} in the arena's units) must be smaller "
                    f"than half_extent ({self.half_extent}) so detectors can spawn outside it"
                )
        _positive("collision_bonus", self.collision_bonus, allow_zero=True)
        _choice("collision_credit", self.collision_credit, CREDITS)
        _choice("hidden_rule", self.hidden_rule, HIDDEN_RULES)
        for name in (*BODY_SIZES, "landmark_range"):
            _positive(name, getattr(self, name))
        _flag("continuous_actions", self.continuous_actions)
        if not isinstance(self.mutation, MutationConfig):
            raise ValueError(
                f"mutation must be a mapping of MutationConfig fields, got {self.mutation!r}"
            )
        _physics(self.physics)
        m = self.mutation
        if m.mode == "cumulative" and m.max_radius < self.interferer_radius:
            raise ValueError(
                f"mutation.max_radius ({m.max_radius}) must be >= interferer_radius "
                f"({self.interferer_radius}): cumulative growth would shrink the agents"
            )
        _plain_ints(self)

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


@dataclass(frozen=True)
class PredictionConfig(SceneConfig):
    """Section 4.2: 4 detectors, 4 red agents confined to the red box (D18)."""

    red_box: float | None = 0.5
    """D18: red agents are confined to [-0.5, 0.5]^2; blue agents spawn outside it."""

    scenario: ClassVar[str] = "prediction"


@dataclass(frozen=True)
class TrackingConfig(SceneConfig):
    """Section 4.3: 4 detectors, 1 red and 2 purple mutable agents, no red box."""

    n_interferers: int = 1
    """Red interference agents."""
    n_mutable: int = 2
    """Purple mutable interference agents (D19)."""

    scenario: ClassVar[str] = "tracking"


@dataclass(frozen=True)
class SimpleTagConfig(_FromDict):
    """openai / mpe2 ``simple_tag`` constants, on our core (parity and benchmarks)."""

    _nested: ClassVar[dict[str, type]] = {"physics": PhysicsConfig}

    num_good: int = 1
    num_adversaries: int = 3
    num_obstacles: int = 2
    max_cycles: int = 25
    continuous_actions: bool = True
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)

    scenario: ClassVar[str] = "simple_tag"

    def __post_init__(self) -> None:
        _count("num_good", self.num_good, 1)
        _count("num_adversaries", self.num_adversaries, 1)
        _count("num_obstacles", self.num_obstacles, 0)
        _count("max_cycles", self.max_cycles, 1)
        _flag("continuous_actions", self.continuous_actions)
        _physics(self.physics)
        _plain_ints(self)


@dataclass(frozen=True)
class WorldCommConfig(_FromDict):
    """openai / mpe2 ``simple_world_comm`` constants (leader with a 4-dim broadcast)."""

    _nested: ClassVar[dict[str, type]] = {"physics": PhysicsConfig}

    num_good: int = 2
    num_adversaries: int = 4
    num_obstacles: int = 1
    num_food: int = 2
    num_forests: int = 2
    max_cycles: int = 25
    continuous_actions: bool = True
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)

    scenario: ClassVar[str] = "simple_world_comm"

    def __post_init__(self) -> None:
        _count("num_good", self.num_good, 1)
        _count("num_adversaries", self.num_adversaries, 1)
        for name in ("num_obstacles", "num_food", "num_forests"):
            _count(name, getattr(self, name), 0)
        if self.num_food < 1:
            raise ValueError("num_food must be >= 1 (good agents' reward needs food)")
        _count("max_cycles", self.max_cycles, 1)
        _flag("continuous_actions", self.continuous_actions)
        _physics(self.physics)
        _plain_ints(self)


CONFIGS: dict[str, type] = {
    "prediction": PredictionConfig,
    "tracking": TrackingConfig,
    "simple_tag": SimpleTagConfig,
    "simple_world_comm": WorldCommConfig,
}


def make_config(scenario: str, overrides: dict[str, Any] | None = None):
    """The default config of ``scenario`` with ``overrides`` (unknown keys rejected)."""
    _choice("scenario", scenario, tuple(CONFIGS))
    return CONFIGS[scenario].from_dict(dict(overrides or {}))
