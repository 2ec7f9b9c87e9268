"""Gripper descriptions read from the compiled ``MjModel``.

Takes a model, gives a ``Hand``: fingertip radius, palm and finger extents, aperture range,
actuator order and ranges, and the joint and site indices (``GripperIndex``) that read the TCP
pose and aperture from ``MjData``. Every stage that needs the gripper's size asks the Hand.
The spatial world's gripper is the sibling pair ``spatial.SpatialGripperIndex`` (mocap-driven,
with its command law) and ``spatial_hand.SpatialHand``.
"""
