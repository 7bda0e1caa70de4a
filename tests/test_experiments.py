"""Every experiment at every point of its sweep, and every option of every config group, composes.

An experiment (``conf/experiment/<name>.yaml``) owns its study: ``python evaluate.py -m
experiment=<name>`` runs the sweep of its ``hydra.sweeper.params`` and, through its aggregate
callback, writes its table into ``results/``. These tests compose (and resolve) each point of each
sweep and each option of each config group found under ``conf/`` in the context of a primary
config that selects that group, so a YAML that no longer composes, an interpolation that points
nowhere or a sweep value that names no option fails here, in seconds, before a sweep starts.
Nothing is instantiated or run.
"""

from __future__ import annotations

import itertools
import re
import warnings
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import IntervalSweep
from hydra.types import RunMode
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict

from mind.report.records import REPO_ROOT
from mind.report.tables import load_table_spec

CONF = REPO_ROOT / "conf"
PRIMARIES = tuple(sorted(p.stem for p in CONF.glob("*.yaml")))
EXPERIMENTS = tuple(sorted(p.stem for p in (CONF / "experiment").glob("*.yaml")))
# folders of conf/ that are not config groups selected by a primary config: the experiments (tested
# on their own, below) and the table specs (loaded by mind.report.tables, tested below)
NOT_GROUPS = ("experiment", "report")
# every run is composed with the paths a Hydra app sets at run time
PATHS = (f"paths.root_dir={REPO_ROOT}", "paths.output_dir=/tmp/mind-compose-test")


def _compose(primary: str, overrides: list[str] | tuple[str, ...], hydra: bool = False) -> DictConfig:
    paths = list(PATHS) if "paths" in _known_choices(primary) else []
    with warnings.catch_warnings():
        # launcher files named as their plugin's schema are validated against it, with a deprecation notice
        warnings.filterwarnings("ignore", message="(?s).*validated against ConfigStore schema")
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            return compose(config_name=primary, overrides=[*paths, *overrides], return_hydra_config=hydra)


def _compose_resolved(primary: str, overrides: list[str] | tuple[str, ...]) -> tuple[dict, dict]:
    """The group choices and the job config with every interpolation resolved (a dangling one raises)."""
    cfg = _compose(primary, overrides, hydra=True)
    choices = OmegaConf.to_container(cfg.hydra.runtime.choices)
    with open_dict(cfg):
        del cfg["hydra"]
    return choices, OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


@cache
def _known_choices(primary: str, *overrides: str) -> dict[str, str | None]:
    """Group override key (``planner/tree``, ``sim@sim.av2``) -> choice, for ``primary`` + ``overrides``."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        loader = GlobalHydra.instance().config_loader()
        defaults = loader.compute_defaults_list(primary, list(overrides), RunMode.MULTIRUN)
    GlobalHydra.instance().clear()
    return dict(defaults.overrides.known_choices)


def _group_dirs() -> list[str]:
    """Every folder under conf/ that holds YAML files, as a group path (``planner/tree``)."""
    groups = {p.parent.relative_to(CONF).as_posix() for p in CONF.rglob("*.yaml") if p.parent != CONF}
    return sorted(g for g in groups if g.split("/")[0] not in NOT_GROUPS)


def _contexts() -> list[tuple[str, tuple[str, ...]]]:
    """Primary configs to select group options in: each one alone, and evaluate with each task."""
    tasks = sorted(p.stem for p in (CONF / "task").glob("*.yaml"))
    return [(p, ()) for p in PRIMARIES] + [("evaluate", (f"task={t}",)) for t in tasks]


def _group_cases() -> Iterator[tuple[str, str, tuple[str, ...], str]]:
    """(group, primary, base overrides, override key) for every group and every primary that selects it.

    Hydra's own groups (``hydra/launcher``) are composed in the first primary only.
    """
    for group in _group_dirs():
        seen: set[str] = set()
        for primary, base in _contexts():
            if primary in seen or (group.startswith("hydra/") and seen):
                continue
            keys = [k for k in _known_choices(primary, *base) if k.split("@")[0] == group]
            if keys:
                seen.add(primary)
                yield group, primary, base, keys[0]
        if not seen:  # an opt-in group (added with +group=option): compose it onto the contexts in turn
            for primary, base in _contexts():
                try:
                    _compose_resolved(primary, [*base, f"+{group}={next(iter(sorted((CONF / group).glob('*.yaml')))).stem}"])
                except Exception:  # noqa: BLE001 - not a group this context takes
                    continue
                yield group, primary, base, f"+{group}"
                break
            else:
                yield group, "", (), ""


GROUP_OPTIONS = [
    pytest.param(primary, base, key, option.stem, id=f"{key or group}={option.stem}@{primary or 'none'}")
    for group, primary, base, key in _group_cases()
    for option in sorted((CONF / group).glob("*.yaml"))
]


@pytest.mark.parametrize(("primary", "base", "key", "option"), GROUP_OPTIONS)
def test_every_option_of_every_group_composes(primary: str, base: tuple[str, ...], key: str, option: str) -> None:
    assert primary, "no primary config (conf/*.yaml) selects or takes this group: an unused config folder?"
    choices, _ = _compose_resolved(primary, [*base, f"{key}={option}"])
    assert choices[key.lstrip("+")] == option


def test_every_primary_config_composes() -> None:
    assert {"evaluate", "train"} <= set(PRIMARIES)
    for primary in PRIMARIES:
        _compose_resolved(primary, [])


# ------------------------------------------------------------------------------------------------
# experiments
# ------------------------------------------------------------------------------------------------


def _sweep_values(key: str, value: str) -> list[str]:
    """The values one sweep parameter takes: a choice list's items, an interval's two ends."""
    (override,) = OverridesParser.create().parse_overrides([f"{key}={value}"])
    if not override.is_sweep_override():
        return [override.get_value_element_as_str()]
    if override.is_discrete_sweep():
        return list(override.sweep_string_iterator())
    sweep = override.value()
    assert isinstance(sweep, IntervalSweep), f"{key}: unexpected sweep {value!r}"
    cast = int if "int(" in value else float
    return [str(cast(sweep.start)), str(cast(sweep.end))]


@cache
def _experiment(name: str) -> DictConfig:
    return _compose("evaluate", [f"experiment={name}"], hydra=True)


def _sweep_axes(name: str) -> list[list[str]]:
    """One list per swept key of ``name``: its ``key=value`` overrides."""
    params = _experiment(name).hydra.sweeper.get("params") or {}
    return [[f"{k}={v}" for v in _sweep_values(k, str(spec))] for k, spec in params.items()]


def _sweep_points(name: str) -> list[tuple[str, ...]]:
    """Sweep points that take every value of every swept key once (the others at their first value).

    The axes are independent overrides, so this catches what the whole product would at a fraction
    of the compositions (Table III: 8 instead of 15).
    """
    axes = _sweep_axes(name)
    points = [tuple(axis[0] for axis in axes)]
    for i, axis in enumerate(axes):
        points += [tuple(value if j == i else other[0] for j, other in enumerate(axes)) for value in axis[1:]]
    return points


SWEEP_POINTS = [
    pytest.param(name, point, id=f"{name}:{','.join(point) or 'no sweep'}")
    for name in EXPERIMENTS
    for point in _sweep_points(name)
]


@pytest.mark.parametrize(("name", "point"), SWEEP_POINTS)
def test_every_experiment_composes_at_every_sweep_point(name: str, point: tuple[str, ...]) -> None:
    choices, cfg = _compose_resolved("evaluate", [f"experiment={name}", *point])
    assert choices["experiment"] == name
    for item in point:
        key, value = item.split("=", 1)
        if key in choices:
            assert choices[key] == value
        else:
            node = OmegaConf.select(OmegaConf.create(cfg), key)
            assert str(node) == value or node == type(node)(value), f"{item}: composed {node!r}"


def test_every_experiment_sweeps_something() -> None:
    """Each study is one command: its sweep axes live in the experiment file."""
    assert {"table1", "table2", "table3"} <= set(EXPERIMENTS)
    for name in EXPERIMENTS:
        sweeper = _experiment(name).hydra.sweeper
        assert sweeper.get("params"), f"conf/experiment/{name}.yaml: no hydra.sweeper.params"
    full = {name: len(list(itertools.product(*_sweep_axes(name)))) for name in ("table2", "table3")}
    from mind.report.labels import ABLATIONS, PAPER_PLANNERS

    assert full == {"table2": 9, "table3": 5 * (len(PAPER_PLANNERS) + len(ABLATIONS))}  # 5 scenarios per planner


def _tables() -> dict[str, list[Path]]:
    """Experiment -> the table files (relative to the repository) its aggregate callback writes."""
    out = {}
    for name in EXPERIMENTS:
        aggregate = _experiment(name).hydra.get("callbacks", {}).get("aggregate")
        if aggregate is not None:
            specs = aggregate.spec if isinstance(aggregate.spec, ListConfig) else [aggregate.spec]
            out[name] = [Path(aggregate.results_dir) / f"{load_table_spec(s).name}.md" for s in specs]
    return out


def test_each_experiment_has_its_own_sweep_dir_and_table() -> None:
    sweep_dirs = {name: _experiment(name).hydra.sweep.dir for name in EXPERIMENTS}
    fixed = [d for d in sweep_dirs.values() if "${now:" not in d]
    assert len(set(fixed)) == len(fixed), f"two experiments share a sweep dir: {sweep_dirs}"
    written = [t for tables in _tables().values() for t in tables]
    assert len(set(written)) == len(written), f"two experiments write one table: {_tables()}"
    assert {"table1", "table2", "table3"} <= set(_tables())


def test_table3_runs_the_paper_planners_and_every_ablation_row_of_them() -> None:
    """experiment=table3 sweeps the paper's planners (its main rows) and every ablation planner; each
    ablation planner is its paper planner with only the keys its own file states changed."""
    from mind.report.labels import ABLATIONS, PAPER_PLANNERS

    cfg = _experiment("table3")
    swept = [v.strip() for v in str(cfg.hydra.sweeper.params.planner).split(",")]
    assert len(swept) == len(set(swept)) and set(swept) == set(PAPER_PLANNERS) | set(ABLATIONS)
    assert _tables()["table3"] == [Path("results/table3.md"), Path("results/table3_ablations.md")]
    assert list(load_table_spec("table3").rows[1].only) == list(PAPER_PLANNERS)
    # (the ego-decision weight gamma is no extra: every planner's own tuning study chooses it)
    assert len(ABLATIONS) >= 12 and {"guard", "margin", "cap", "input_budget", "velocity_fit"} <= {
        name.removeprefix(base + "_") for name, base in ABLATIONS.items()}

    def flat(node, prefix=""):
        items = {}
        for key, value in node.items():
            if isinstance(value, DictConfig):
                items.update(flat(value, f"{prefix}{key}."))
            else:
                items[f"{prefix}{key}"] = value
        return items

    for name, base in ABLATIONS.items():
        ablation = flat(_compose("evaluate", ["task=closed_loop", f"planner={name}"]).planner)
        paper = flat(_compose("evaluate", ["task=closed_loop", f"planner={base}"]).planner)
        stated = flat(OmegaConf.load(CONF / "planner" / f"{name}.yaml"))
        stated.pop("defaults", None)
        changed = {k for k in ablation.keys() | paper.keys() if ablation.get(k) != paper.get(k)}
        assert changed == {k for k in stated if stated[k] != paper.get(k)} and "name" in changed, name
        assert ablation["guard.enabled"] is (name.endswith("_guard")), name  # the paper's planners have no guard


def test_every_committed_table_comes_from_an_experiment_that_make_reproduce_runs() -> None:
    """``make reproduce`` runs every experiment that writes a table, and every paper table under
    results/ is written by one experiment."""
    tables = _tables()
    results = REPO_ROOT / "results"
    committed = {p.relative_to(REPO_ROOT) for p in results.glob("table[0-9]*.md")}
    written = {t for paths in tables.values() for t in paths}
    assert committed <= written, "a table under results/ that no experiment writes"
    assert {Path("results/table1.md"), Path("results/table2.md"), Path("results/table3.md")} <= committed
    makefile = (REPO_ROOT / "Makefile").read_text()
    listed = re.search(r"^EXPERIMENTS \?=((?:.*\\\n)*.*)$", makefile, re.MULTILINE)
    assert listed is not None, "Makefile: no EXPERIMENTS list"
    assert set(listed.group(1).replace("\\\n", " ").split()) == set(tables)


def test_table_specs_load() -> None:
    for path in sorted((CONF / "report").glob("*.yaml")):
        assert load_table_spec(path).name == path.stem
