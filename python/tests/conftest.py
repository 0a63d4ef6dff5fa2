import os
import subprocess

import numpy as np
import pytest

MODELS = os.environ.get("OCTOMESH_MODELS_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "models"))
BINARY = os.environ.get("OCTOMESH_BINARY")


@pytest.fixture
def bracket():
    import octomesh
    return octomesh.read(os.path.join(MODELS, "bracket.stl"))


def run_cli(*args):
    """The octomesh command line (the one this build made)."""
    if not BINARY:
        pytest.skip("OCTOMESH_BINARY is not set (run through ctest)")
    return subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)


def box(lo, hi):
    """An outward axis-aligned box, two triangles a face."""
    v = np.array([[hi[a] if (c >> a) & 1 else lo[a] for a in range(3)] for c in range(8)], dtype=float)
    quads = [(0, 4, 6, 2), (1, 3, 7, 5), (0, 1, 5, 4), (2, 6, 7, 3), (0, 2, 3, 1), (4, 5, 7, 6)]
    f = [t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
    return v, np.array(f)
