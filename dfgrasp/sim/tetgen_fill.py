"""TetGen in an interpreter of its own: ``python -m dfgrasp.sim.tetgen_fill SURFACE FILLED``.

TetGen aborts its process on some bad input (a surface through itself), so `deformable` runs it
in a child process, whose end becomes the error; a fresh interpreter (``subprocess``) because a
benchmark worker is a daemonic process, which may not start multiprocessing children.
``SURFACE`` is an ``.npz`` with ``vertices`` and ``faces``; ``FILLED`` gets ``nodes`` and
``tets``, or ``error`` with TetGen's reason.
"""

from __future__ import annotations

import faulthandler
import os
import sys
from pathlib import Path

import numpy as np
import tetgen

# TetGen fills the closed surface (plc) without adding points on it (nobisect: the flex's
# surface is the body mesh) and without refining for quality: the flex's dofs are the grid
# nodes, the tetrahedra only carry the mass and stiffness integration onto them.
OPTIONS = dict(plc=True, nobisect=True, quality=False, quiet=True, nowarning=True)


def main(surface: str, filled: str) -> int:
    faulthandler.disable()  # an abort is reported by the parent, without a stack dump
    data = np.load(surface)
    os.chdir(Path(filled).parent)  # TetGen leaves _skipped.face/.node in the working folder
    try:
        nodes, tets, *_ = tetgen.TetGen(data["vertices"], data["faces"]).tetrahedralize(**OPTIONS)
    except RuntimeError as exc:
        np.savez(filled, error=str(exc))
    else:
        np.savez(filled, nodes=nodes, tets=tets)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
