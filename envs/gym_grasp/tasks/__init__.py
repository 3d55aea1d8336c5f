"""One file per task, as in Gymnasium-Robotics: each defines the task's `GraspEnv` subclass, its scene
and success test; its name, horizon and observation types are its `TaskSpec` in `gym_grasp.TASKS`."""
