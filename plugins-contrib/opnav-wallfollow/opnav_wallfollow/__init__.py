"""opnav plugin: learner `wall-follow`, a Bug-family controller (head for the goal, follow
the obstacle boundary when blocked).

It learns nothing (``trainable = False``) and runs with the `greedy` selector: `values()`
scores each action by how close its turn comes to the heading the controller wants,
-|turn - wanted| in radians, so greedy selection takes the nearest action. Two modes:

- **go to goal**: want the target bearing, while the way towards the target is clear;
- **follow the boundary**: when it is not, keep the obstacle on one `side` at
  `wall_distance`, until the way towards the target is clear again *and* the robot is
  `leave_margin` closer to the target than where it met the obstacle. The second condition
  is the leave rule of Bug2 (V. Lumelsky and A. Stepanov, "Path-planning strategies for a
  point mobile automaton moving amidst unknown obstacles of arbitrary shape",
  Algorithmica 2, 1987): it stops the robot leaving the boundary where it started, which
  is what traps a pure go-to-goal controller in a concave obstacle.

Everything comes from the percept and the sensor's beam angles (`angles`, radians, in the
order of `Percept.ranges`; sonar-16 exposes them): the way towards the target is clear when
every beam within `cone_deg` of the target bearing reads more than the lesser of the target
distance and `lookahead`. The boundary is followed along the tangent at the nearest beam,
bent towards or away from it by the error to `wall_distance`; a boundary that falls
farther than `wall_distance + lookahead` is let go. The robot has no odometry, so Bug2's
M-line is replaced by the distance rule. A blocked move leaves the target distance exactly
unchanged, which no free move does: that is the controller's bumper.

The controller is stateful: each `values()` call is one control step (the runner calls it
once per step), and `begin_episode()`, which the runner calls after every reset of the
world, forgets the previous episode. Its mode is per-episode memory, not a learned
parameter: the checkpoint is empty.
"""

from __future__ import annotations

from opnav.plugin import hookimpl

__version__ = "0.1.0"


@hookimpl
def opnav_register_learners():
    # Imported here, not at the top: loading the plugin (`opnav --help`) costs neither numpy
    # nor pydantic; the controller is imported when the components are listed, and built later.
    from opnav.plugin import LearnerSpec
    from opnav_wallfollow.controller import WallFollowConfig

    return [
        LearnerSpec(
            name="wall-follow",
            factory="opnav_wallfollow.controller:build_wall_follow",
            config=WallFollowConfig,
            selector="greedy",
            summary="Bug2-style controller: head for the goal, follow the obstacle boundary when blocked (not trained)",
        )
    ]
