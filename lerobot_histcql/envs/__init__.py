"""LeRobot env configs of this package (`--env.type=grasp`, `--env.type=robomimic`).

Each module registers one `EnvConfig` subclass and imports neither MuJoCo nor the simulator: LeRobot
builds the gym env from the config's gym id when `lerobot-eval` or the trainer asks for one.
"""
