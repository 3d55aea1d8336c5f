"""One module per task; each defines a `GraspEnv` subclass."""
