"""The gripper's numbers in one place: what a method may know about it and what the
controller needs. tests/sim/test_gripper.py checks them against dfgrasp/mjcf/gripper/gripper.xml."""

from __future__ import annotations

from dfgrasp.types import GripperSpec

PAD_FACE_OPEN_M = 0.100  # pad face to grasp centre with a finger fully open
PAD_HALF_WIDTH_M = 0.012  # pad face: 24 x 24 mm
PAD_HALF_HEIGHT_M = 0.012
FINGER_DAMPING = 5.0  # N*s/m on each finger slide
MAX_FORCE_N = 100.0  # finger motor limit

GRIPPER = GripperSpec(
    max_opening_m=2 * PAD_FACE_OPEN_M,
    max_force_n=MAX_FORCE_N,
    pad_material="soft silicone rubber",
    pad_size_m=(2 * PAD_HALF_WIDTH_M, 2 * PAD_HALF_HEIGHT_M),
)
