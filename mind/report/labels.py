"""Display names of the planner variants: the one registry line a new ``conf/planner/<name>.yaml`` adds.

:data:`PLANNERS` maps a planner variant's name (its config file ``conf/planner/<name>.yaml``, the
``planner=<name>`` choice) to how tables and figures name it:

* ``planner``: the closed-loop planner, as Table III's method rows and any planner table show it;
* ``tree``: the scenario-tree builder the planner runs (its ``planner.tree`` preset of the same
  name), as Table II's method rows and Fig. 9's panels show it; ``None`` for a planner without a
  scenario tree (MB+CP's model-based hypotheses).

Readers: the table specs ``conf/report/*.yaml`` take their method labels from here through the
resolver ``${planner_labels:planner}`` / ``${planner_labels:tree}`` (:func:`register_resolver`,
called by :func:`mind.report.table_spec.load_table_spec`), which also orders the rows as this mapping
does; :func:`mind.viz.trees.render_fig9` titles its panels with :func:`tree_label`. Adding a planner
variant: README, "Adding a planner variant".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from omegaconf import OmegaConf

RESOLVER = "planner_labels"
ABLATIONS_RESOLVER = "planner_ablations"


@dataclass(frozen=True)
class PlannerLabels:
    """How a planner variant is named in tables and figures.

    Attributes:
        planner: display name of the closed-loop planner (Table III: ``MIND``, ``NN+CP``).
        tree: display name of its scenario-tree builder (Table II, Fig. 9: ``AIME``, ``SS``);
            ``None`` when the planner builds no scenario tree.
    """

    planner: str
    tree: str | None = None

    def __post_init__(self) -> None:
        for key in ("planner", "tree"):
            value = getattr(self, key)
            if value is None and key == "tree":
                continue
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"PlannerLabels.{key}: a non-empty name is needed, got {value!r}")


# one line per conf/planner/<name>.yaml, in the order the tables list their methods
PLANNERS: dict[str, PlannerLabels] = {
    "mb_cp": PlannerLabels(planner="MB+CP"),
    "nn_cp": PlannerLabels(planner="NN+CP", tree="SS"),
    "ss": PlannerLabels(planner="SS", tree="SS"),
    "aime": PlannerLabels(planner="MIND", tree="AIME"),
    "bf_srch": PlannerLabels(planner="BF-SRCH", tree="BF-SRCH"),
    # Table III's ablation rows (conf/planner/<base>_<extra>.yaml): the paper's planner plus one extra
    "mb_cp_simple": PlannerLabels(planner="MB+CP, simple (fixed 1 s branch, 2 x 2 hypotheses, expectation)"),
    "mb_cp_guard": PlannerLabels(planner="MB+CP + emergency guard"),
    "nn_cp_guard": PlannerLabels(planner="NN+CP + emergency guard", tree="SS"),
    "aime_guard": PlannerLabels(planner="MIND + emergency guard", tree="AIME"),
    "mb_cp_margin": PlannerLabels(planner="MB+CP + collision margin"),
    "nn_cp_margin": PlannerLabels(planner="NN+CP + collision margin", tree="SS"),
    "aime_margin": PlannerLabels(planner="MIND + collision margin", tree="AIME"),
    "nn_cp_input_budget": PlannerLabels(planner="NN+CP + input budget", tree="SS"),
    "aime_input_budget": PlannerLabels(planner="MIND + input budget", tree="AIME"),
    "aime_cap": PlannerLabels(planner="MIND + branch cap", tree="AIME"),
    "aime_velocity_fit": PlannerLabels(planner="MIND + one-step velocities", tree="AIME"),
    "aime_prob_floor": PlannerLabels(planner="MIND + pruning floor", tree="AIME"),
}
# the paper's planners of Table III's main rows, in table order
PAPER_PLANNERS: tuple[str, ...] = ("mb_cp", "nn_cp", "aime")
# every Table III ablation row: planner -> the paper planner it extends
ABLATIONS: dict[str, str] = {name: base for name in PLANNERS for base in PAPER_PLANNERS
                             if name.startswith(base + "_")}

_KINDS = ("planner", "tree")


def planner_labels(name: str) -> PlannerLabels:
    """The registry entry of planner variant ``name``.

    Raises:
        KeyError: ``name`` has no entry; the message lists the registered variants.
    """
    try:
        return PLANNERS[name]
    except KeyError:
        raise KeyError(
            f"planner {name!r} has no display names in mind.report.labels.PLANNERS "
            f"(registered: {sorted(PLANNERS)}); add one line for it"
        ) from None


def tree_label(name: str, default: str | None = None) -> str:
    """Display name of the scenario-tree builder ``name`` (a ``planner.tree`` preset / variant name).

    Args:
        name: ``ss``, ``aime``, ``bf_srch`` or another registered variant.
        default: returned when ``name`` is not registered or builds no tree; ``None`` raises instead.
    Raises:
        KeyError: ``name`` is unknown or has no tree, and no ``default`` is given.
    """
    entry = PLANNERS.get(name)
    if entry is not None and entry.tree is not None:
        return entry.tree
    if default is not None:
        return default
    if entry is None:
        planner_labels(name)  # raises, listing the registered variants
    raise KeyError(f"planner {name!r} builds no scenario tree (mind.report.labels.PLANNERS)")


def labels(kind: str) -> Mapping[str, str]:
    """Variant name -> display name of every registered variant that has one, in registry order.

    Args:
        kind: ``planner`` (closed-loop planner names) or ``tree`` (scenario-tree builder names).
    Raises:
        ValueError: ``kind`` is neither.
    """
    if kind not in _KINDS:
        raise ValueError(f"planner labels: kind {kind!r} is not one of {_KINDS}")
    out = {name: getattr(entry, kind) for name, entry in PLANNERS.items()}
    return MappingProxyType({name: label for name, label in out.items() if label is not None})


def register_resolver() -> None:
    """Register with OmegaConf (idempotent) ``${planner_labels:<kind>}``, the mapping :func:`labels`
    gives, and ``${planner_ablations:}``, :data:`ABLATIONS` (each ablation row -> its paper planner)."""
    if not OmegaConf.has_resolver(RESOLVER):
        OmegaConf.register_new_resolver(RESOLVER, lambda kind: dict(labels(str(kind))))
    if not OmegaConf.has_resolver(ABLATIONS_RESOLVER):
        OmegaConf.register_new_resolver(ABLATIONS_RESOLVER, lambda: dict(ABLATIONS))
