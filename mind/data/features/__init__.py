"""Scene tensors from scenarios: instance-centric features and relative pose embeddings.

Implements DESIGN §3.3 (SIMPL-style representation). Every token (agent or map element) is
described in its own local frame, and the geometry between tokens is carried by pairwise
relative pose embeddings (RPE), so a rigid motion of the whole scene leaves every feature
unchanged.

Conventions (all computed in float64, stored as float32):

* **Scene frame**: the ego's pose (position, heading) at the current step; ``origin`` gives it
  in the map frame. ``agent_pose`` / ``lane_pose`` are in the scene frame.
* **Padding** (collation and the builders agree): zeros, masks False, ``agent_track_index = -1``,
  ``agent_type = ObjectType.UNKNOWN``.

One module per job, from the map to the batch:

* :mod:`~mind.data.features.config`: :class:`FeatureConfig` and the shared constants;
* :mod:`~mind.data.features.map_tokens`: map tokens and lane topology of a map (once per map);
* :mod:`~mind.data.features.route_command`: the route command (map matching of the ego's path);
* :mod:`~mind.data.features.command_routes`: the left / straight / right routes of a fork;
* :mod:`~mind.data.features.rpe`: the relative pose embedding;
* :mod:`~mind.data.features.assembly`: frame transforms into :class:`~mind.data.batch.SceneInputs`
  and the state-level builder :func:`build_from_states`;
* :mod:`~mind.data.features.scenario_inputs`: agent selection and :func:`build_scene_inputs`;
* :mod:`~mind.data.features.collate`: collation and trimming of batches.

This ``__init__`` re-exports the public names below as the package's API, so code reads
``from mind.data.features import FeatureConfig, build_scene_inputs``; the modules hold the code.
"""

from mind.data.features.assembly import build_from_states
from mind.data.features.collate import collate_scene_inputs, trim_scene_inputs
from mind.data.features.config import FEATURE_CODE_VERSION, KIND_INDEX, PAD_AGENT_TYPE, FeatureConfig
from mind.data.features.map_tokens import MapTokens, build_map_tokens
from mind.data.features.route_command import (
    route_points_from_polyline,
    route_polyline_from_path,
    scenario_route_polyline,
)
from mind.data.features.rpe import relative_pose_encoding
from mind.data.features.scenario_inputs import build_scene_inputs, select_agents

__all__ = [
    "FEATURE_CODE_VERSION",
    "KIND_INDEX",
    "PAD_AGENT_TYPE",
    "FeatureConfig",
    "MapTokens",
    "build_from_states",
    "build_map_tokens",
    "build_scene_inputs",
    "collate_scene_inputs",
    "relative_pose_encoding",
    "route_points_from_polyline",
    "route_polyline_from_path",
    "scenario_route_polyline",
    "select_agents",
    "trim_scene_inputs",
]
