"""The study's layers: the report reads records and runs nothing."""

from __future__ import annotations

import json
import subprocess
import sys

EXECUTION = ["runner", "launchers", "processes", "commands", "datasets", "store", "provenance", "cli"]


def test_the_report_imports_no_execution_code():
    code = (
        "import json, sys; import lerobot_histcql.study.report; "
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('lerobot_histcql.study'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(out.stdout)
    assert "lerobot_histcql.study.records" in loaded
    assert not [m for m in loaded if m.rsplit(".", 1)[-1] in EXECUTION], loaded
