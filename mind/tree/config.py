"""Settings of a scenario-tree builder (AIME, single shot, brute-force search).

One frozen dataclass covers all three methods: they share one code path
(:func:`mind.tree.builder.build_tree`) and differ only in the branching rule, merging, pruning
and what happens at the depth bound. Its defaults are AIME's; the presets
``conf/planner/tree/{aime,ss,bf_srch}.yaml`` extend ``base.yaml`` (these defaults) and state only
where they differ, so the YAML is the one place of the SS and BF-SRCH settings
(:func:`tree_preset` reads them in Python). Every value can be overridden from the command line,
and a bad value fails in ``__post_init__`` with a message naming the key.

Time is counted in steps of ``dt_s`` from the planning time (step 0 = now); a node covers the
absolute steps ``t_start + 1 .. t_end``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum
from pathlib import Path
from typing import Any

from mind.types import DT_S, NUM_FUTURE_STEPS
from mind.utils.config_schema import compose_file
from mind.utils.validate import check_numeric_fields

PRESET_DIR = Path(__file__).resolve().parents[2] / "conf" / "planner" / "tree"


class BranchRule(str, Enum):
    """How the branching time of a node is chosen."""

    UNCERTAINTY = "uncertainty"  # AIME: first check step where the sigma growth ratio exceeds beta
    FIXED = "fixed"  # BF-SRCH: every ``branch_interval_steps``
    NONE = "none"  # SS: never branch

    @classmethod
    def parse(cls, value: str | BranchRule) -> BranchRule:
        if isinstance(value, BranchRule):
            return value
        try:
            return cls(str(value).lower())
        except ValueError as err:
            raise ValueError(
                f"tree.branching: unknown rule {value!r}; expected one of {[r.value for r in cls]}"
            ) from err


@dataclass(frozen=True)
class TreeConfig:
    """Numeric settings of a scenario-tree builder.

    Attributes:
        name: label used in records and logs (``"aime"``, ``"ss"``, ``"bf_srch"``).
        branching: :class:`BranchRule` (or its string value).
        beta: uncertainty-change-rate tolerance; a node branches at the first check step ``t`` where
            ``max_agents sigma_t / sigma_start > beta`` (paper eq. 6, upstream 9).
        check_stride_steps: the rate is checked at absolute steps that are multiples of this (upstream 2).
        branch_interval_steps: fixed branching interval for :attr:`BranchRule.FIXED` (1 s = 10 steps).
        delta_rad: homotopy quantisation factor delta of the interaction modality (upstream pi/6).
        max_depth: depth bound d_max of scenario nodes (the root has depth 0).
        abandon_at_max_depth: a node at ``max_depth`` that would still branch is dropped (AIME, paper
            §IV-C); when False it is kept as an end node truncated to the horizon (BF-SRCH).
        horizon_steps: tree horizon T in steps (60 for prediction / Table II, 50 for planning).
        prob_floor: prune candidate scenarios whose path probability is below this (0 disables).
        route_deviation_m: prune candidates whose ego mean at the end of the prediction lies farther
            than this from the commanded route beyond its sigma (``None`` disables).
        merge: merge sibling scenarios of the same interaction modality.
        accumulate_covariance: a child's covariance is its own prediction's plus its parent's at the
            branch time (positions propagate through linear Gaussian dynamics), as upstream.
        use_route: pass the route command to the predictor (conditioned prediction).
        chunk_size: most pseudo-observations per network call (BF-SRCH splits a depth into chunks).
        max_branch_nodes: compute budget: at most this many scenarios branch per depth (the most
            probable); the others that would branch end at the horizon with their current
            prediction (``null``: no cap, the paper's AIME). One network evaluation costs about
            as much per scene on a CPU at any batch size, so this bounds the tree-building time.
        velocity_window_steps: a pseudo-observation's velocity at a predicted step is the slope, at that
            step, of a least-squares polynomial fitted to the positions of the last this many steps
            (causal; observed steps included). 1 = one-step backward difference. Predicted means
            jitter from step to step (each step is an independent network output), and one-step
            differences turn a few centimetres of jitter into a velocity error of about 1 m/s and a
            random heading for a standing agent, which the network then re-predicts as moving.
        velocity_fit_order: degree of that polynomial (2 is exact for constant acceleration, so the
            fit does not lag a braking agent; 1 is a linear fit and lags by half the window).
        min_heading_speed_mps: below this predicted speed a pseudo-observation keeps the previous heading.
        dt_s: step length in seconds.
    """

    name: str = "aime"
    branching: BranchRule | str = BranchRule.UNCERTAINTY
    beta: float = 9.0
    check_stride_steps: int = 2
    branch_interval_steps: int = 10
    delta_rad: float = math.pi / 6
    max_depth: int = 5
    abandon_at_max_depth: bool = True
    horizon_steps: int = NUM_FUTURE_STEPS
    prob_floor: float = 1e-3
    route_deviation_m: float | None = 10.0
    merge: bool = True
    accumulate_covariance: bool = True
    use_route: bool = True
    chunk_size: int = 512
    max_branch_nodes: int | None = None
    velocity_window_steps: int = 9
    velocity_fit_order: int = 2
    min_heading_speed_mps: float = 0.5
    dt_s: float = DT_S

    def canonical(self) -> TreeConfig:
        """This config with the settings its branching rule never reads reset to their defaults
        (``beta`` / ``check_stride_steps`` unless ``uncertainty``, ``branch_interval_steps`` unless
        ``fixed``), so two configs that build the same trees compare equal."""
        default = TreeConfig()
        changes: dict[str, object] = {}
        if self.branching is not BranchRule.UNCERTAINTY:
            changes.update(beta=default.beta, check_stride_steps=default.check_stride_steps)
        if self.branching is not BranchRule.FIXED:
            changes.update(branch_interval_steps=default.branch_interval_steps)
        return replace(self, **changes)

    def __post_init__(self) -> None:
        object.__setattr__(self, "branching", BranchRule.parse(self.branching))
        check_numeric_fields(self, "tree")  # types first: `beta=abc` names tree.beta, not a TypeError from `>`
        _require(self.beta > 1.0, "beta", f"must be > 1 (a ratio of sigmas), got {self.beta}")
        _require_int(self.check_stride_steps, "check_stride_steps", minimum=1)
        _require_int(self.branch_interval_steps, "branch_interval_steps", minimum=1)
        _require(
            math.isfinite(self.delta_rad) and 0.0 < self.delta_rad <= 2 * math.pi,
            "delta_rad",
            f"must lie in (0, 2*pi], got {self.delta_rad}",
        )
        _require_int(self.max_depth, "max_depth", minimum=1)
        _require_int(self.horizon_steps, "horizon_steps", minimum=1)
        _require(
            0.0 <= self.prob_floor < 1.0, "prob_floor", f"must lie in [0, 1), got {self.prob_floor}"
        )
        if self.route_deviation_m is not None:
            _require(
                math.isfinite(self.route_deviation_m) and self.route_deviation_m >= 0.0,
                "route_deviation_m",
                f"must be >= 0 or null, got {self.route_deviation_m}",
            )
        _require_int(self.chunk_size, "chunk_size", minimum=1)
        if self.max_branch_nodes is not None:
            _require_int(self.max_branch_nodes, "max_branch_nodes", minimum=1)
        _require_int(self.velocity_window_steps, "velocity_window_steps", minimum=1)
        _require_int(self.velocity_fit_order, "velocity_fit_order", minimum=1)
        if self.velocity_window_steps > 1:
            _require(
                self.velocity_fit_order < self.velocity_window_steps,
                "velocity_fit_order",
                f"must be < velocity_window_steps ({self.velocity_window_steps}), got {self.velocity_fit_order}",
            )
        _require(
            self.min_heading_speed_mps >= 0.0,
            "min_heading_speed_mps",
            f"must be >= 0, got {self.min_heading_speed_mps}",
        )
        _require(self.dt_s > 0.0, "dt_s", f"must be > 0, got {self.dt_s}")
        for key in ("merge", "abandon_at_max_depth", "accumulate_covariance", "use_route"):
            _require(isinstance(getattr(self, key), bool), key, f"must be a bool, got {getattr(self, key)!r}")


def tree_preset(name: str, **overrides: Any) -> TreeConfig:
    """The tree preset ``conf/planner/tree/<name>.yaml`` (``aime``, ``ss``, ``bf_srch``), with
    ``overrides`` replacing fields (validated as any TreeConfig), e.g. ``tree_preset("ss", horizon_steps=30)``.

    Raises:
        ValueError: no such preset (the message lists the presets), or a bad override value.
    """
    from hydra.utils import instantiate

    path = PRESET_DIR / f"{name}.yaml"
    if not path.is_file():
        available = sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))
        raise ValueError(f"tree preset {name!r}: no {path}; available: {available}")
    cfg = instantiate(compose_file(path))
    if not isinstance(cfg, TreeConfig):
        raise ValueError(f"{path}: builds a {type(cfg).__name__}, not a TreeConfig")
    return replace(cfg, **overrides)


def _require(ok: bool, key: str, message: str) -> None:
    if not ok:
        raise ValueError(f"tree.{key}: {message}")


def _require_int(value: object, key: str, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"tree.{key}: must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"tree.{key}: must be >= {minimum}, got {value}")
