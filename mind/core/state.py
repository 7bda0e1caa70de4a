"""Named indices of the ego state and control vectors (every stage reads states through them).

State ``[x, y, v, yaw, a, steer]`` (m, m, m/s, rad, m/s², rad); control ``[jerk, steer_rate]``
(m/s³, rad/s). The dynamics are :mod:`mind.planning.dynamics`.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Final


class S(IntEnum):
    """Named indices of the ego state vector."""

    X = 0
    Y = 1
    V = 2
    YAW = 3
    ACC = 4
    STEER = 5


class U(IntEnum):
    """Named indices of the ego control vector."""

    JERK = 0
    STEER_RATE = 1


STATE_DIM: Final[int] = len(S)
CONTROL_DIM: Final[int] = len(U)
