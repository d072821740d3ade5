"""The pusher: a rigid rod on the Panda's flange, registered as a robosuite gripper.

The Panda hand's palm sits 3.6 cm above its fingertips, so it cannot push a box of ordinary
height below its top edge; the person in the video pushes with a pole, and so does the robot.
The rod is a capsule of radius :data:`ROD_RADIUS` whose axis is the end-effector's approach
axis; the end-effector site (``grip_site``) lies on the axis :data:`TIP_TO_SITE` above the tip.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from robosuite.models.grippers import register_gripper
from robosuite.models.grippers.gripper_model import GripperModel

ROD_RADIUS = 0.012
"""Radius of the rod, metres."""
TIP_TO_SITE = 0.032
"""Distance along the rod from its lowest point to the end-effector site, metres."""

_XML = Path(__file__).resolve().parent / "assets" / "push_rod.xml"

ROD_FRICTION = float(ET.parse(_XML).find(".//geom[@name='rod_collision']").get("friction").split()[0])
"""The rod's own sliding friction coefficient (its collision geom in ``assets/push_rod.xml``);
against the box MuJoCo takes the larger of the two geoms' coefficients."""


@register_gripper
class PushRod(GripperModel):
    """A passive rod (no actuators, 0 DoF): ``robosuite.make(..., gripper_types="PushRod")``."""

    def __init__(self, idn=0):
        super().__init__(str(_XML), idn=idn)

    def format_action(self, action):
        return action

    @property
    def init_qpos(self):
        return None
