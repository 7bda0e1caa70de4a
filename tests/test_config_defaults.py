"""A default is written once: the YAML in conf/ states only what differs and names only keys that are read.

Every settings dataclass is the one place of its defaults: a YAML node of one names it in a
defaults list (``- /schema@<package>: <module.Class>``, :mod:`mind.utils.config_schema`), which
brings every field at its default, and the file states what differs. Every YAML file under conf/
(Hydra's own plugin configs in ``hydra/`` and the table specs in ``report/`` aside) is checked in
every composition below: each primary config alone, with each option of each group it selects,
evaluate with each task, and each experiment at each planner of its sweep. The rules:

1. **Keys are read.** Every key of a ``_target_`` node, in each file and in each composed config,
   is a field of its dataclass or a parameter of its class / function (Hydra's ``_target_``,
   ``_partial_``, ``_convert_``, ``_recursive_``, ``_args_`` aside; a target taking ``**kwargs``
   takes any key). A key that a task takes out of the node before building it is listed in
   :data:`READ_ELSEWHERE` with its reader.
2. **No repeats.** A value of a ``_target_`` node equal to the one the node already holds when the
   file is merged (the dataclass default, or what a file merged before set) changes nothing, and
   fails when that holds in every composition the file takes part in. An experiment may restate a
   default that a planner file changed, since there it changes something. Records in a list (a
   scenario, a scripted agent) have no schema; a value equal to the field's default fails there.
3. **Contradictions are visible.** The file whose defaults list brings a node's schema is the
   node's base file. A value there that differs from the dataclass default contradicts it: a reader
   of the dataclass and a reader of the base file see different values. A differing value belongs
   in a file that extends the base (a preset such as ``planner/tree/ss.yaml``, a variant such as
   ``model/paper.yaml``, a mixin, an experiment), in an overlay that only the command line appends
   (``+data/synthetic_world=av2_like``: the defaults stay the standard and the overlay is the
   variant), or, where the default cannot move, in the base file on a line (or under a comment)
   that names the default it departs from (the word "default").
4. **Settings dataclasses come from their schema.** A ``_target_:`` line naming a ``mind`` dataclass
   outside a list would bring no defaults, so the file would have to restate them all.

Class and function targets (a data module, a planner, a task runner, Lightning and torch classes)
take wiring parameters: no schema brings their defaults, so the YAML states the ones it exposes to
the command line, and rules 2-3 compare them only with what other files set.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import inspect
import re
import warnings
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.types import RunMode
from omegaconf import DictConfig, ListConfig, OmegaConf

from mind.utils.config_schema import SCHEMA_GROUP, field_defaults, resolve_dataclass, schema_node

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"
NOT_CHECKED = ("hydra", "report")
PRIMARIES = tuple(sorted(p.stem for p in CONF.glob("*.yaml")))
HYDRA_KEYS = frozenset({"_target_", "_partial_", "_convert_", "_recursive_", "_args_"})
PATHS = (f"paths.root_dir={REPO}", "paths.output_dir=/tmp/mind-config-defaults-test")
READ_ELSEWHERE = {
    ("mind.data.datamodule.SceneDataModule", "root"): "mind/tasks/closed_loop.py: the AV2 root of its episodes",
    ("mind.planning.planners.NetworkTreePlanner", "guard"): "mind/tasks/closed_loop.py: the emergency brake",
    ("mind.planning.model_based.ModelBasedPlanner", "guard"): "mind/tasks/closed_loop.py: the emergency brake",
}
ABSENT = object()


# ------------------------------------------------------------------------------------------------
# compositions
# ------------------------------------------------------------------------------------------------


def _compose(primary: str, overrides: tuple[str, ...]) -> tuple[list[Any], DictConfig]:
    """The merge order (Hydra's defaults list) and the composed config (with its ``hydra`` node)."""
    full = [*PATHS, *overrides] if "paths" in _choices(primary) else list(overrides)
    GlobalHydra.instance().clear()
    with warnings.catch_warnings(), initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        # launcher files named as their plugin's schema are validated against it, with a deprecation notice
        warnings.filterwarnings("ignore", message="(?s).*validated against ConfigStore schema")
        loader = GlobalHydra.instance().config_loader()
        defaults = loader.compute_defaults_list(primary, full, RunMode.RUN).defaults
        cfg = compose(config_name=primary, overrides=full, return_hydra_config=True)
    GlobalHydra.instance().clear()
    return defaults, cfg


@cache
def _choices(primary: str, *overrides: str) -> dict[str, str | None]:
    """Group override key (``planner/tree``, ``sim@sim.av2``) -> option, for ``primary`` + ``overrides``."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        loader = GlobalHydra.instance().config_loader()
        choices = dict(loader.compute_defaults_list(primary, list(overrides), RunMode.RUN).overrides.known_choices)
    GlobalHydra.instance().clear()
    return choices


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def _sweep_planners(experiment: str) -> list[str]:
    """The planners an experiment sweeps (``hydra.sweeper.params.planner``), or none."""
    _, cfg = _compose("evaluate", (f"experiment={experiment}",))
    spec = (cfg.hydra.sweeper.get("params") or {}).get("planner")
    if spec is None:
        return []
    (override,) = OverridesParser.create().parse_overrides([f"planner={spec}"])
    return list(override.sweep_string_iterator()) if override.is_sweep_override() else [str(spec)]


@cache
def appended_groups() -> frozenset[str]:
    """Config groups (folders of conf/) that no defaults list selects: overlays the command line appends."""
    contexts = [(p, ()) for p in PRIMARIES] + [("evaluate", (f"task={t}",)) for t in _options("task")]
    selected = {"experiment"} | {key.split("@")[0] for primary, base in contexts for key in _choices(primary, *base)}
    groups = {p.parent.relative_to(CONF).as_posix() for p in CONF.rglob("*.yaml") if p.parent != CONF}
    return frozenset(g for g in groups if g.split("/")[0] not in NOT_CHECKED and g not in selected)


def compositions() -> Iterator[tuple[str, tuple[str, ...]]]:
    """(primary, overrides) of every composition the rules are checked in: each context below, each
    option of each group in the first context that selects the group, each experiment at each
    planner of its sweep, and each option of a group that only the command line appends."""
    contexts = [(p, ()) for p in PRIMARIES] + [("evaluate", (f"task={t}",)) for t in _options("task")]
    seen: set[tuple[str, tuple[str, ...]]] = set(contexts)
    done: set[str] = set()
    for primary, base in contexts:
        for key in _choices(primary, *base):
            group = key.split("@")[0]
            if key in done or group.split("/")[0] in (*NOT_CHECKED, SCHEMA_GROUP, "experiment"):
                continue
            done.add(key)
            seen.update((primary, (*base, f"{key}={option}")) for option in _options(group))
    for experiment in _options("experiment"):
        planners = _sweep_planners(experiment) or [None]
        for planner in planners:
            seen.add(("evaluate", (f"experiment={experiment}", *([f"planner={planner}"] if planner else []))))
    # groups that no defaults list selects (appended on the command line, ``+data/synthetic_world=av2_like``):
    # each option in the first context where it composes
    for group in sorted(appended_groups()):
        for option in _options(group):
            context = next((c for c in contexts if _composes(c[0], (*c[1], f"+{group}={option}"))), None)
            assert context is not None, f"conf/{group}/{option}.yaml: `+{group}={option}` composes in no context"
            seen.add((context[0], (*context[1], f"+{group}={option}")))
    yield from sorted(seen)


def _composes(primary: str, overrides: tuple[str, ...]) -> bool:
    try:
        _compose(primary, overrides)
    except Exception:  # noqa: BLE001 - any composition error: try the next context
        return False
    return True


# ------------------------------------------------------------------------------------------------
# the walk over each file in merge order
# ------------------------------------------------------------------------------------------------


@dataclass
class Findings:
    """What the rules found, over all compositions."""

    files: set[str] = field(default_factory=set)
    unknown: set[str] = field(default_factory=set)
    unknown_composed: dict[str, str] = field(default_factory=dict)  # finding -> first composition
    repeats: dict[tuple[str, str], list[bool]] = field(default_factory=lambda: defaultdict(list))
    contradictions: set[str] = field(default_factory=set)
    schemaless: set[str] = field(default_factory=set)


@cache
def _target(path: str) -> Any:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


@cache
def _parameters(path: str) -> tuple[dict[str, Any], bool]:
    """``({name: default or ABSENT}, takes **kwargs)`` of a target."""
    obj = _target(path)
    if dataclasses.is_dataclass(obj):
        return {k: (ABSENT if v is dataclasses.MISSING else v) for k, v in field_defaults(obj).items()}, False
    params, var_kw = {}, False
    for p in inspect.signature(obj).parameters.values():
        if p.kind is p.VAR_KEYWORD:
            var_kw = True
        elif p.kind is not p.VAR_POSITIONAL:
            params[p.name] = ABSENT if p.default is p.empty else p.default
    return params, var_kw


def _is_mind_dataclass(path: object) -> bool:
    return isinstance(path, str) and path.startswith("mind.") and dataclasses.is_dataclass(_target(path))


def _plain(value: Any) -> Any:
    """Comparable form: enums by value, sequences as tuples, bools apart from numbers."""
    if isinstance(value, enum.Enum):
        return _plain(value.value)
    if isinstance(value, (list, tuple, ListConfig)):
        return tuple(_plain(v) for v in value)
    if isinstance(value, bool):
        return ("bool", value)
    return value


def _same(a: Any, b: Any) -> bool:
    return _plain(a) == _plain(b)


def _is_interpolation(value: Any) -> bool:
    return isinstance(value, str) and "${" in value


def _select(cfg: DictConfig, path: tuple[str | int, ...]) -> Any:
    node: Any = cfg
    for key in path:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError, ValueError):
            return None
    return node


def _leaves(node: Any, path: tuple) -> Iterator[tuple[tuple, Any]]:
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    else:
        yield path, node


def _nodes(node: Any, path: tuple) -> Iterator[tuple]:
    if isinstance(node, dict):
        yield path
        for k, v in node.items():
            yield from _nodes(v, (*path, k))


@cache
def _comment_lines(config_path: str) -> dict[tuple, str]:
    """Key path in the file -> its line with the comment lines right above it (lower case)."""
    text = (CONF / f"{config_path}.yaml").read_text()
    lines = text.splitlines()
    out: dict[tuple, str] = {}

    def visit(node: yaml.Node, path: tuple) -> None:
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                line = key.start_mark.line
                above = line
                while above > 0 and lines[above - 1].lstrip().startswith("#"):
                    above -= 1
                out[(*path, key.value)] = "\n".join(lines[above : line + 1]).lower()
                visit(value, (*path, key.value))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                visit(item, (*path, i))

    root = yaml.compose(text)
    if root is not None:
        visit(root, ())
    return out


def _says_default(config_path: str, key: tuple) -> bool:
    text = _comment_lines(config_path).get(key, "")
    return "#" in text and "default" in text[text.index("#"):]


class _FileWalk:
    """Checks one file of one composition against what the files merged before it left."""

    def __init__(self, findings: Findings, cfg: DictConfig, config_path: str, state: dict, defaults: dict,
                 base_file: dict) -> None:
        self.f, self.cfg, self.file = findings, cfg, config_path
        self.state, self.defaults, self.base_file = state, defaults, base_file

    def node(self, node: dict, path: tuple, rel: tuple, record: bool = False) -> None:
        composed = _select(self.cfg, path)
        target = composed.get("_target_") if isinstance(composed, DictConfig) and "_target_" in composed else None
        params, var_kw = _parameters(target) if isinstance(target, str) else ({}, True)
        if "_target_" in node and not record and _is_mind_dataclass(node["_target_"]):
            self.f.schemaless.add(f"{self.file}: {'.'.join(map(str, rel)) or '<root>'}: _target_ {node['_target_']} "
                                  f"(use `- /{SCHEMA_GROUP}@<package>: {node['_target_']}` in the defaults list)")
        for key, value in node.items():
            if not path and not rel and key == "hydra":
                continue
            sub, sub_rel = (*path, key), (*rel, key)
            name = ".".join(map(str, sub_rel))
            if isinstance(target, str) and key not in HYDRA_KEYS and key not in params and not var_kw \
                    and (target, key) not in READ_ELSEWHERE:
                self.f.unknown.add(f"{self.file}: {name}: not a field or parameter of {target}")
            if isinstance(value, dict):
                self.node(value, sub, sub_rel)
            elif isinstance(value, list) and any(isinstance(v, dict) for v in value):
                for i, item in enumerate(value):
                    if isinstance(item, dict):
                        self.node(item, (*sub, i), (*sub_rel, i), record=True)
            else:
                self.leaf(value, sub, sub_rel, name, record, target, params)

    def leaf(self, value: Any, path: tuple, rel: tuple, name: str, record: bool, target: Any, params: dict) -> None:
        before = self.state.get(path, ABSENT)
        self.state[path] = value
        if not isinstance(target, str) or _is_interpolation(value) or path[-1] in HYDRA_KEYS:
            return
        if record:
            default = params.get(path[-1], ABSENT) if _is_mind_dataclass(target) else ABSENT
            self.f.repeats[(self.file, name)].append(default is not ABSENT and _same(default, value))
            return
        self.f.repeats[(self.file, name)].append(before is not ABSENT and _same(before, value))
        default = self.defaults.get(path, ABSENT)
        if default is ABSENT or _same(default, value) or self._base_of(path[:-1]) != self.file \
                or self.file.rpartition("/")[0] in appended_groups():
            return
        if not _says_default(self.file, rel):
            self.f.contradictions.add(f"{self.file}: {name}: {value!r}, the dataclass default is {default!r}")

    def _base_of(self, node_path: tuple) -> str | None:
        for n in range(len(node_path), -1, -1):
            if node_path[:n] in self.base_file:
                return self.base_file[node_path[:n]]
        return None


def _check_composed(findings: Findings, node: Any, path: tuple, where: str) -> None:
    """Rule 1 over a composed config: keys that group defaults place in a ``_target_`` node count too."""
    if isinstance(node, DictConfig):
        target = node.get("_target_") if "_target_" in node else None
        params, var_kw = _parameters(target) if isinstance(target, str) else ({}, True)
        for key in node.keys():
            if not path and key == "hydra":
                continue
            if isinstance(target, str) and key not in HYDRA_KEYS and key not in params and not var_kw \
                    and (target, key) not in READ_ELSEWHERE:
                name = ".".join(map(str, (*path, key)))
                findings.unknown_composed.setdefault(f"{name}: not a field or parameter of {target}", where)
            _check_composed(findings, node._get_node(key), (*path, key), where)
    elif isinstance(node, ListConfig):
        for i in range(len(node)):
            _check_composed(findings, node._get_node(i), (*path, i), where)


def _check(findings: Findings, primary: str, overrides: tuple[str, ...]) -> None:
    defaults_list, cfg = _compose(primary, overrides)
    _check_composed(findings, cfg, (), f"{primary} {' '.join(overrides)}".strip())
    state: dict[tuple, Any] = {}  # leaf path -> the value the files merged so far left there
    defaults: dict[tuple, Any] = {}  # leaf path -> the dataclass default a schema brought
    base_file: dict[tuple, str] = {}  # node path -> the file whose defaults list brought its schema
    for entry in defaults_list:
        path = entry.config_path
        if path is None or path.split("/")[0] == "hydra" or entry.package.split(".")[0] == "hydra":
            continue
        prefix = tuple(entry.package.split(".")) if entry.package else ()
        if path.split("/")[0] == SCHEMA_GROUP:
            node = schema_node(resolve_dataclass(path.split("/", 1)[1]))
            for leaf, value in _leaves(node, prefix):
                state[leaf] = defaults[leaf] = value
            for node_path in _nodes(node, prefix):
                base_file[node_path] = entry.parent
            continue
        findings.files.add(path)
        raw = OmegaConf.to_container(OmegaConf.load(CONF / f"{path}.yaml"), resolve=False)
        assert isinstance(raw, dict), f"conf/{path}.yaml: not a mapping"
        raw.pop("defaults", None)
        _FileWalk(findings, cfg, path, state, defaults, base_file).node(raw, prefix, ())


@pytest.fixture(scope="module")
def findings() -> Findings:
    out = Findings()
    for primary, overrides in compositions():
        _check(out, primary, overrides)
    return out


# ------------------------------------------------------------------------------------------------
# the rules
# ------------------------------------------------------------------------------------------------


def _report(items: set[str] | list[str]) -> str:
    return "\n  " + "\n  ".join(sorted(items))


def _fail_if(items: set[str], what: str) -> None:
    if items:
        pytest.fail(f"{what}:{_report(items)}", pytrace=False)


def test_every_config_file_is_checked(findings: Findings) -> None:
    files = {p.relative_to(CONF).with_suffix("").as_posix() for p in CONF.rglob("*.yaml")}
    _fail_if({f for f in files if f.split("/")[0] not in NOT_CHECKED} - findings.files,
             "files that no composition of this test reaches")


def test_every_key_is_read(findings: Findings) -> None:
    composed = {f"{finding} (composed: {where})" for finding, where in findings.unknown_composed.items()}
    _fail_if(findings.unknown | composed, "keys that no target reads")


def test_no_value_repeats_what_the_node_holds(findings: Findings) -> None:
    _fail_if({f"{file}: {key}" for (file, key), flags in findings.repeats.items() if all(flags)},
             "values equal to the default or to what an earlier file set, in every composition")


def test_a_value_that_differs_from_its_default_is_visible(findings: Findings) -> None:
    _fail_if(findings.contradictions, "values in a node's base file that differ from the dataclass default (move the "
             "default, move the value to a file that extends the base, or say on its line which default it departs from)")


def test_settings_dataclasses_come_from_their_schema(findings: Findings) -> None:
    _fail_if(findings.schemaless, "settings nodes without their schema")


def test_read_elsewhere_keys_are_still_read() -> None:
    """Each exception names a module that still reads the key (so a stale entry fails)."""
    for (target, key), reader in READ_ELSEWHERE.items():
        module = REPO / reader.split(":")[0]
        assert re.search(rf"""["']{key}["']""", module.read_text()), f"{module} no longer reads {key!r} of {target}"
