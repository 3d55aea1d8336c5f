"""`python -m lerobot_histcql.presets NAME`: print the preset's file path (no NAME: list them)."""

import sys

from lerobot_histcql.presets import available_presets, preset_path

if len(sys.argv) < 2:
    print("\n".join(available_presets()))
else:
    try:
        print(preset_path(sys.argv[1]))
    except ValueError as err:
        sys.exit(f"error: {err}")
