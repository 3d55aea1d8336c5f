"""Test fixtures: small robomimic-format and teleop-format HDF5 files (the writers live in the package)."""

from lerobot_histcql.converters.samples import (  # noqa: F401
    TELEOP_DEFAULT_OBS_TYPES,
    write_robomimic_hdf5,
    write_teleop_hdf5,
)
