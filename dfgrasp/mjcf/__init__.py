"""MuJoCo models shipped with the package: ``gripper/`` (the force-controlled gripper) and
``scenes/`` (the tabletop and clutter scenes that include it); see ``dfgrasp.paths``."""
