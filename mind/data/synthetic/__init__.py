"""Synthetic interactive traffic in the AV2 schema (intersection, street, highway).

Public API: :class:`SyntheticConfig`, :func:`generate_scenario`, :func:`generate_scene`,
:func:`resample_future`, :func:`export_av2`, and the reactive driver core
(:func:`mind.data.synthetic.drivers.step` over :class:`SimState`).
"""

from mind.data.synthetic.config import SyntheticConfig
from mind.data.synthetic.drivers import DriverParams, SimState, World, step
from mind.data.synthetic.export import export_av2
from mind.data.synthetic.generator import (
    SyntheticScene,
    finite_difference_accel,
    generate_scenario,
    generate_scene,
    oriented_box_overlaps,
    resample_future,
)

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
