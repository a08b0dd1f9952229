"""The three tasks: their objects, the scripted expert's targets and physics-checked stages.

Expert targets are fixed in object frames, so they move exactly with the objects:

* pick: ``T_pick = T_object @ G`` with the grasp ``G`` fixed in the object's frame;
* place: ``T_place = T_receiver @ H @ inv(T_object_in_gripper)``, with the object's goal
  pose ``H`` fixed in the receiver's frame and the grasp as it really is after the pick
  (read from the simulation);
* faucet: the push pose at the lever's tip and, every control step, the opening
  direction (the lever's tangent), both in the handle's current frame.

One module per task; :mod:`.base` holds what they share (execution primitives, the
feasibility test, contacts) and :mod:`.instances` the named object instances.
"""

from riemann.sim.tasks.base import Direction, Task
from riemann.sim.tasks.instances import all_instances, instance_names
from riemann.sim.tasks.mug_on_rack import MugOnRack
from riemann.sim.tasks.plane_on_shelf import PlaneOnShelf
from riemann.sim.tasks.turn_faucet import TurnFaucet

TASK_CLASSES: dict[str, type[Task]] = {
    "mug_on_rack": MugOnRack,
    "plane_on_shelf": PlaneOnShelf,
    "turn_faucet": TurnFaucet,
}

__all__ = [
    "TASK_CLASSES",
    "Direction",
    "MugOnRack",
    "PlaneOnShelf",
    "Task",
    "TurnFaucet",
    "all_instances",
    "instance_names",
]
