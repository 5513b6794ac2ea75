"""The pure numerical rules, one implementation each, shared by every engine.

Every function here is pure: numbers or numpy arrays in, numbers out; no simulator, no
robot state, and randomness only through an explicit ``numpy.random.Generator``. The
asynchronous robots and the lock-step oracles (:mod:`protocols.oracles`) call the same
functions, so both mean exactly the same thing.

- :mod:`protocols.rules.consensus`: preference rows, averaging, sharpening, group weights,
  role claims.
- :mod:`protocols.rules.motion`: orbiting, springs, walls and line and loop slots of
  aggregation.
- :mod:`protocols.rules.loop_geometry`: the scalar loop geometry of climbing and reshaping.
- :mod:`protocols.rules.loop_measure`: what an observer measures of a loop.

The consensus and motion rules are re-exported here, so ``from protocols import rules`` and
``rules.dominant(...)`` reach them.
"""

from protocols.rules.consensus import (
    SHARPEN_POWER,
    SHARPEN_THRESHOLD,
    best_free_role,
    claim_beats,
    consensus_update,
    consensus_update_stacked,
    dominant,
    entropy,
    equal_average,
    force_option,
    group_sizes,
    initial_preferences,
    l1_spread,
    loop_consistent,
    loop_tie_break,
    sharpen,
    sharpening_multipliers,
    shift_left,
    shift_right,
    stalemate_weights,
    tie_break_weight,
    weighted_average,
)
from protocols.rules.motion import (
    dead_zone,
    des_solver,
    deviate_from_normal,
    heading_vector,
    orbit_heading,
    reflect,
    rot90ccw,
    seek_velocity,
    spring_sum,
    turn_from_wall,
    unit,
)

__all__ = [
    "SHARPEN_POWER", "SHARPEN_THRESHOLD", "best_free_role", "claim_beats", "consensus_update",
    "consensus_update_stacked", "dominant", "entropy", "equal_average", "force_option",
    "group_sizes", "initial_preferences", "l1_spread", "loop_consistent", "loop_tie_break",
    "sharpen", "sharpening_multipliers", "shift_left", "shift_right", "stalemate_weights",
    "tie_break_weight",
    "weighted_average", "dead_zone", "des_solver", "deviate_from_normal", "heading_vector",
    "orbit_heading", "reflect", "rot90ccw", "seek_velocity", "spring_sum", "turn_from_wall",
    "unit",
]  # fmt: skip
