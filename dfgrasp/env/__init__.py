"""The grasp episode as an environment: dm_control/dm_env, and Gymnasium (registered on import).

    env = dfgrasp.env.make("apple")              # a dm_env.Environment (dm_control)
    gymnasium.make("dfgrasp/Grasp-v0", produce="apple")

`make` builds the scene of one produce instance (generated into the instance store if
missing, with its measured F_min), places it with ``seed``, settles it, renders the three
RGB-D views and runs perception once: the perceived grasp is where the gripper goes; what
varies between policies is the grip force over time. See `dfgrasp.env.environment` for the
action, observation, reward and termination, `dfgrasp.env.policies` for the built-in methods as
policies and the user-policy factory.
"""

from __future__ import annotations

import gymnasium

from dfgrasp.env.environment import (LABELS, OBSERVATIONS, PERCEIVED, EpisodeSetup,
                                     GraspEnvironment, hold, run_policy)
from dfgrasp.env.policies import HoldForce, SlipStepForce, load_policy_factory, plan_policy
from dfgrasp.env.settings import EnvSettings, GymSettings
from dfgrasp.env.setup import make, make_from, prepare_scene

GYM_ID = "dfgrasp/Grasp-v0"
if GYM_ID not in gymnasium.registry:
    gymnasium.register(id=GYM_ID, entry_point="dfgrasp.env.gym:make_gym_env",
                       vector_entry_point="dfgrasp.env.vector:make_vector_env")

__all__ = ["GYM_ID", "LABELS", "OBSERVATIONS", "PERCEIVED", "EnvSettings", "EpisodeSetup",
           "GraspEnvironment", "GymSettings", "HoldForce", "SlipStepForce", "hold",
           "load_policy_factory", "make", "make_from", "plan_policy", "prepare_scene", "run_policy"]
