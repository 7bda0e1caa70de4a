"""Settings dataclasses as Hydra config nodes: the one place where a default is written.

A YAML file names the dataclass of a node in its defaults list instead of a ``_target_`` line::

    defaults:
      - /schema@_here_: mind.tree.config.TreeConfig          # the file's own node
      - /schema@features: mind.data.features.FeatureConfig   # a child node (relative package)
      - _self_

and Hydra composes there ``{"_target_": <the class>, <every init field>: <its default>}``, nested
settings dataclasses as nested nodes with their own ``_target_``. So the YAML states only the
values that differ from the dataclass, every field can still be overridden from the command line
(``planner.tree.beta=5``, no ``+``), a misspelt key still fails at composition (Hydra's struct
mode), and the resolved config saved with a run (``.hydra/config.yaml``, ``record.json``) still
lists every effective value.

The nodes come from :class:`SchemaSource`, a Hydra config source (scheme ``mind-schema://``,
group ``schema``) that :class:`SchemaSearchPath` adds to every config search path; Hydra finds
both through the plugin module ``hydra_plugins/mind_config_schema.py`` beside the ``mind``
package, as it finds its launcher and sweeper plugins. A class is imported when its node is
first composed.

Field values become config values as follows: ``None``, ``bool``, ``int``, ``float``, ``str`` as
they are; an ``Enum`` member as its ``value``; a tuple or list as a list; a dataclass instance
(``field(default_factory=...)`` of a settings dataclass) as a nested node; a field without a
default as ``???`` (Hydra's mandatory value). Any other default raises ``TypeError`` naming the
field, so a schema never holds a value YAML cannot state.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
from collections.abc import Sequence
from pathlib import Path, PurePath
from typing import Any

from hydra.core.config_search_path import ConfigSearchPath
from hydra.core.object_type import ObjectType
from hydra.plugins.config_source import ConfigLoadError, ConfigResult, ConfigSource
from hydra.plugins.search_path_plugin import SearchPathPlugin
from omegaconf import MISSING, DictConfig, OmegaConf

__all__ = [
    "SCHEMA_GROUP",
    "SchemaSearchPath",
    "SchemaSource",
    "compose_file",
    "field_defaults",
    "resolve_dataclass",
    "schema_node",
]

SCHEMA_GROUP = "schema"
SCHEME = "mind-schema"


def resolve_dataclass(path: str) -> type:
    """The dataclass named by a dotted path (``mind.tree.config.TreeConfig``).

    Raises:
        ValueError: the path does not name an importable dataclass (the message names the path).
    """
    module_name, _, name = path.rpartition(".")
    if not module_name:
        raise ValueError(f"schema {path!r}: expected a dotted path module.Class")
    try:
        obj = getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"schema {path!r}: cannot import it ({err})") from err
    if not (isinstance(obj, type) and dataclasses.is_dataclass(obj)):
        raise ValueError(f"schema {path!r}: not a dataclass (a class or function target keeps _target_ in YAML)")
    return obj


def field_defaults(cls: type) -> dict[str, Any]:
    """``{field: default}`` of the init fields of a dataclass, in declaration order.

    ``default_factory`` fields give a fresh value of the factory; a field without a default maps to
    :data:`dataclasses.MISSING`.
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
        else:
            out[f.name] = dataclasses.MISSING
    return out


def schema_node(cls: type) -> dict[str, Any]:
    """The config node of a settings dataclass: ``_target_`` and every init field's default."""
    node: dict[str, Any] = {"_target_": _class_path(cls)}
    for key, value in field_defaults(cls).items():
        node[key] = MISSING if value is dataclasses.MISSING else _config_value(value, f"{cls.__name__}.{key}")
    return node


def _class_path(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _config_value(value: Any, key: str) -> Any:
    if isinstance(value, enum.Enum):  # before the scalars: a str / int Enum is a str / int too
        return value.value
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [_config_value(v, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, PurePath):
        return str(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        node: dict[str, Any] = {"_target_": _class_path(type(value))}
        for f in dataclasses.fields(value):
            if f.init:
                node[f.name] = _config_value(getattr(value, f.name), f"{key}.{f.name}")
        return node
    raise TypeError(f"schema field {key}: default {value!r} ({type(value).__name__}) has no config form")


class SchemaSource(ConfigSource):
    """Hydra config source of the ``schema`` group: ``schema/<dotted.Class>`` is :func:`schema_node`.

    The group cannot be listed (any importable dataclass is an option), so :meth:`list` is empty.
    """

    @staticmethod
    def scheme() -> str:
        return SCHEME

    def load_config(self, config_path: str) -> ConfigResult:
        name = self._class_name(config_path)
        if name is None:
            raise ConfigLoadError(f"{config_path}: not a config of the {SCHEMA_GROUP!r} group")
        return ConfigResult(
            config=OmegaConf.create(schema_node(resolve_dataclass(name))),
            path=f"{self.scheme()}://{self.path}",
            provider=self.provider,
            header={"package": None},
        )

    def available(self) -> bool:
        return True

    def is_group(self, config_path: str) -> bool:
        return config_path.strip("/") == SCHEMA_GROUP

    def is_config(self, config_path: str) -> bool:
        return self._class_name(config_path) is not None

    def list(self, config_path: str, results_filter: ObjectType | None) -> list[str]:
        return []

    @staticmethod
    def _class_name(config_path: str) -> str | None:
        path = config_path.strip("/").removesuffix(".yaml")
        group, _, name = path.partition("/")
        return name if group == SCHEMA_GROUP and "." in name and "/" not in name else None


class SchemaSearchPath(SearchPathPlugin):
    """Adds :class:`SchemaSource` (``mind-schema://``) to the config search path of every app."""

    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        search_path.append(provider="mind-schema", path=f"{SCHEME}://")


def compose_file(path: str | Path, overrides: Sequence[str] = ()) -> DictConfig:
    """One YAML file composed on its own, outside a Hydra app: its defaults list (schemas included;
    relative entries are looked up in the file's folder), then ``overrides`` (Hydra syntax,
    ``key=value``).

    Raises:
        FileNotFoundError: the file is missing.
        ValueError: the file does not compose, or an override names a key it does not have (the
            message names the file).
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException

    path = Path(path).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"config {path} not found")
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(version_base="1.3", config_dir=str(path.parent)):
            return compose(config_name=path.stem, overrides=list(overrides))
    except HydraException as err:
        raise ValueError(f"{path}: {err}") from err
