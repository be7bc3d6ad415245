"""What a cold ``lfd convert`` loads: numba on a background thread, no pydantic for a template.

The checks of imports run in a new interpreter: what a process has imported is the point.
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
    assert done.stderr == "", done.stderr  # nothing printed by a thread either
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_conversion_imports_every_module_the_thread_imports() -> None:
    # The thread must not add work: a plain conversion (no thread) imports them all itself.
    found = _run(
        "import json, sys\n"
        "import numpy as np\n"
        "from conversion.pipeline import NUMBA_IMPORTS, convert\n"
        "rng = np.random.default_rng(1)\n"
        "picture = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)\n"
        "depth = np.linspace(1.0, 3.0, 48 * 64, dtype=np.float32).reshape(48, 64)\n"
        "convert(picture, depth=depth, depth_kind='metric', views=4)\n"
        "print(json.dumps({name: name in sys.modules for name in NUMBA_IMPORTS}))\n"
    )
    assert found and all(found.values()), found


def test_the_thread_imports_numba_and_none_of_lfds_modules() -> None:
    # None of lfd's modules: the main thread imports those, so no import lock is ever
    # wanted by both threads in turn.
    found = _run(
        "import json, sys\n"
        "from conversion.pipeline import NUMBA_IMPORTS, start_numba_import\n"
        "ours = lambda: {m for m in sys.modules if m.split('.')[0] in ('conversion', 'lfd')}\n"
        "before = ours()\n"
        "thread = start_numba_import()\n"
        "thread.join(180)\n"
        "print(json.dumps({'alive': thread.is_alive(), 'daemon': thread.daemon,\n"
        "    'missing': [n for n in NUMBA_IMPORTS if n not in sys.modules],\n"
        "    'added': sorted(ours() - before - {'conversion._numba_loading'})}))\n"
    )
    assert found == {"alive": False, "daemon": False, "missing": [], "added": []}


def test_a_numba_that_cannot_be_imported_is_left_for_the_kernels_to_report() -> None:
    found = _run(
        "import json, sys\n"
        "sys.modules['numba'] = None  # import numba -> ImportError\n"
        "from conversion.pipeline import start_numba_import\n"
        "thread = start_numba_import()\n"
        "thread.join(60)\n"
        "try:\n"
        "    import conversion._numba_loading\n"
        "    raised = None\n"
        "except ImportError as error:\n"
        "    raised = isinstance(error, ImportError)\n"
        "print(json.dumps({'alive': thread.is_alive(), 'raised': raised}))\n"
    )
    assert found == {"alive": False, "raised": True}


def test_a_template_by_name_converts_as_its_validated_profile_without_pydantic() -> None:
    from conversion.pipeline import convert
    from lfd.profiles import load_template

    rng = np.random.default_rng(7)
    picture = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    depth = rng.uniform(1.0, 4.0, (60, 80)).astype(np.float32)
    for model_id in ("lkg-go", "lkg-16-gen3-portrait"):  # a Gen3 one: subpixel cells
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
