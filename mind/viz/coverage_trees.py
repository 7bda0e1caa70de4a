"""Fig. 9 of Table II: the trees of SS, AIME and BF-SRCH on one sequence, titled with their coverage.

The task (:mod:`mind.tasks.aime_effectiveness`, ``task.render_figure=true``) gives the tree
configs of the panels; :func:`render_coverage_trees` builds the trees it was not handed, scores
each against the reference panel's modalities on the counted agents
(:class:`~mind.tree.coverage.ModalityAgentRule`) and draws them with
:func:`mind.viz.trees.render_fig9`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from mind.data.scenario import Scenario
from mind.tree.builder import Predictor, build_tree
from mind.tree.config import TreeConfig
from mind.tree.coverage import ModalityAgentRule, coverage_of, root_prediction
from mind.tree.metrics import distinct_modalities
from mind.tree.observation import RootObservation
from mind.tree.scenario_tree import ScenarioTree
from mind.viz.trees import render_fig9


def render_coverage_trees(
    predictor: Predictor,
    scenario: Scenario,
    root: RootObservation,
    configs: Mapping[str, TreeConfig],
    rule: ModalityAgentRule,
    out_path: str | Path,
    *,
    reference_name: str = "bf_srch",
    reuse: tuple[TreeConfig, ScenarioTree] | None = None,
    max_scenarios: int = 60,
) -> Path:
    """Draw Fig. 9 for ``scenario`` into the PNG ``out_path``.

    Args:
        predictor: the network (eval mode), ``forward(SceneInputs, use_route) -> JointPrediction``.
        scenario: the sequence (at its current step).
        root: its root observation (every tree is grown from it).
        configs: panel name -> tree config, in panel order; ``configs[reference_name]`` is the
            reference whose ``delta_rad`` and ``use_route`` the coverage uses.
        rule: the counted agents, selected on the root prediction.
        out_path: PNG path (parents created).
        reference_name: the reference panel.
        reuse: ``(config, tree)`` already built from ``root``: a panel whose config equals
            ``config`` shows ``tree`` instead of building it again.
        max_scenarios: most leaf scenarios drawn per panel.
    Returns:
        ``out_path``.
    """
    reference = configs[reference_name]
    means = root_prediction(predictor, root, reference.use_route)
    agents = rule.select(means, root.inputs.agent_pose[0, :, :2].double().numpy(),
                         root.inputs.agent_mask[0].numpy().astype(bool))
    trees = {}
    for name, tree_cfg in configs.items():
        if reuse is not None and tree_cfg == reuse[0]:
            trees[name] = reuse[1]
        else:
            trees[name] = build_tree(predictor, root, tree_cfg).tree
    ref_mods = distinct_modalities(trees[reference_name], reference.delta_rad, agents)
    coverage = {name: coverage_of(distinct_modalities(t, reference.delta_rad, agents), ref_mods)
                for name, t in trees.items()}
    return render_fig9(scenario, trees, Path(out_path), coverage=coverage, agents=agents, max_scenarios=max_scenarios)
