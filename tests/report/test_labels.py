"""The planner registry (mind/report/labels.py): one line per planner variant, read by tables and Fig. 9."""

from __future__ import annotations

import warnings

import pytest
from hydra import compose, initialize_config_dir

from mind.report import labels
from mind.report.labels import PLANNERS, PlannerLabels, planner_labels, tree_label
from mind.report.records import REPO_ROOT
from mind.report.table_spec import load_table_spec

CONF = REPO_ROOT / "conf"


def _planner_variants() -> set[str]:
    """Files of conf/planner/ that compose into a planner of their own name (not mixins or bases)."""
    names = set()
    for path in sorted((CONF / "planner").glob("*.yaml")):
        with warnings.catch_warnings(), initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            warnings.simplefilter("ignore")
            cfg = compose(config_name="evaluate", overrides=[f"planner={path.stem}"])
        if cfg.planner.get("name") == path.stem:
            names.add(path.stem)
    return names


def test_every_planner_variant_has_its_registry_line() -> None:
    variants = _planner_variants()
    assert {"aime", "nn_cp", "mb_cp"} <= variants
    assert variants == set(PLANNERS), "conf/planner/<name>.yaml and mind.report.labels.PLANNERS differ"


def test_tables_and_figures_take_their_method_labels_from_the_registry() -> None:
    table2, table3 = load_table_spec("table2"), load_table_spec("table3")
    assert dict(table2.rows[1].labels) == dict(labels.labels("tree"))
    assert dict(table3.rows[1].labels) == dict(labels.labels("planner"))
    assert all(tree_label(name) == entry.tree for name, entry in PLANNERS.items() if entry.tree is not None)


def test_a_new_registry_line_reaches_the_table_specs(monkeypatch) -> None:
    monkeypatch.setitem(PLANNERS, "aime_x", PlannerLabels(planner="MIND-X", tree="AIME-X"))
    assert load_table_spec("table3").rows[1].label("aime_x") == "MIND-X"
    assert load_table_spec("table2").rows[1].label("aime_x") == "AIME-X"
    # registry order is the row order: the new variant comes last
    assert list(load_table_spec("table3").rows[1].labels)[-1] == "aime_x"


def test_labels_keep_registry_order_and_skip_planners_without_a_tree(monkeypatch) -> None:
    monkeypatch.setattr(labels, "PLANNERS", {"b": PlannerLabels("B"), "a": PlannerLabels("A", tree="TA")})
    assert list(labels.labels("planner").items()) == [("b", "B"), ("a", "A")]
    assert dict(labels.labels("tree")) == {"a": "TA"}
    with pytest.raises(ValueError, match="kind"):
        labels.labels("trees")


def test_unknown_names_fail_loudly_listing_the_registered_ones() -> None:
    with pytest.raises(KeyError, match=r"'no_such'.*registered: \[.*'aime'"):
        planner_labels("no_such")
    with pytest.raises(KeyError, match="registered"):
        tree_label("no_such")
    no_tree = next(name for name, entry in PLANNERS.items() if entry.tree is None)
    with pytest.raises(KeyError, match="no scenario tree"):
        tree_label(no_tree)
    assert tree_label("no_such", default="no_such") == "no_such"


@pytest.mark.parametrize(("planner", "tree"), [("", None), ("X", ""), (3, None)], ids=["empty", "empty-tree", "int"])
def test_planner_labels_need_names(planner, tree) -> None:
    with pytest.raises(ValueError, match="PlannerLabels"):
        PlannerLabels(planner=planner, tree=tree)
