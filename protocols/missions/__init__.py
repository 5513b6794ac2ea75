"""Missions: the stages run one after another in each robot, from a registry of stage specs."""
