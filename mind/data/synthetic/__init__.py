"""Synthetic interactive traffic in the AV2 schema (intersection, street, highway).

Public API: :class:`SyntheticConfig`, :func:`generate_scenario`, :func:`generate_scene`,
:func:`resample_future`, :func:`export_av2`, and the reactive driver core
(:func:`mind.data.synthetic.drivers.step` over :class:`SimState`). The names below are re-exported
here as the package's API; the modules hold the code: ``layouts`` (road layouts, built with
``map_builder`` and ``route_tables``), ``driver_state``, ``drivers``, ``interactions`` and
``lane_choice`` (the reactive drivers), ``sampling``, ``rollout``, ``checks`` and ``generator``
(scenes), ``export`` (AV2 files).
"""

from mind.data.synthetic.checks import finite_difference_accel, oriented_box_overlaps
from mind.data.synthetic.config import SyntheticConfig
from mind.data.synthetic.driver_state import DriverParams, SimState, World
from mind.data.synthetic.drivers import step
from mind.data.synthetic.export import export_av2
from mind.data.synthetic.generator import SyntheticScene, generate_scenario, generate_scene, resample_future

__all__ = [
    "DriverParams",
    "SimState",
    "SyntheticConfig",
    "SyntheticScene",
    "World",
    "export_av2",
    "finite_difference_accel",
    "generate_scenario",
    "generate_scene",
    "oriented_box_overlaps",
    "resample_future",
    "step",
]
