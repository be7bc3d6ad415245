"""What a cold ``lfd convert`` loads: no pydantic for a shipped template, the same results.

The check of imports runs in a new interpreter: what a process has imported is the point.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]


def _run(code: str) -> dict[str, object]:
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=240
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr == "", done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_template_by_name_converts_as_its_validated_profile_without_pydantic() -> None:
    from conversion.pipeline import convert
    from lfd.profiles import load_template

    rng = np.random.default_rng(7)
    picture = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    depth = rng.uniform(1.0, 4.0, (60, 80)).astype(np.float32)
    # Gen3 templates' cells: tests/lfd/profiles/test_conversion_targets.py (same targets).
    for model_id in ("lkg-go",):
        by_name = convert(picture, profile=model_id, depth=depth, depth_kind="metric", views=6)
        validated = load_template(model_id)
        by_profile = convert(picture, profile=validated, depth=depth, depth_kind="metric", views=6)
        assert by_name.profile_name == by_profile.profile_name == model_id
        np.testing.assert_array_equal(by_name.panel, by_profile.panel)
        np.testing.assert_array_equal(by_name.quilt, by_profile.quilt)
        assert by_name.layout == by_profile.layout
    found = _run(
        "import json, sys\n"
        "import numpy as np\n"
        "from conversion.pipeline import convert\n"
        "picture = np.zeros((40, 30, 3), np.uint8)\n"
        "convert(picture, profile='lkg-portrait', depth=np.ones((40, 30), np.float32),\n"
        "        depth_kind='metric', views=4)\n"
        "print(json.dumps({'pydantic': 'pydantic' in sys.modules}))\n"
    )
    assert found == {"pydantic": False}
