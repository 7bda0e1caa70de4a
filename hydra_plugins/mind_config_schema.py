"""Hydra plugin module of the project: the ``schema`` config group of settings dataclasses.

Hydra imports every module of the ``hydra_plugins`` namespace package on the Python path when an
app or a ``compose`` call starts, and registers the plugin classes it finds here: the config
source of ``schema/<dotted.Class>`` nodes and the search-path entry that makes it visible. See
:mod:`mind.utils.config_schema`.
"""

from mind.utils.config_schema import SchemaSearchPath, SchemaSource

__all__ = ["SchemaSearchPath", "SchemaSource"]
