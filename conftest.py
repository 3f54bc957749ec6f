"""Top-level pytest configuration.

The notebook checks (``pytest notebooks --nbval-lax``) run the committed notebooks in quick mode and write their
outputs into a scratch folder, never into the source tree: the kernels inherit ``STGMM_QUICK`` and
``STGMM_OUT_DIR`` from this process (see ``stgmm_lib.notebook.setup_notebook``).
"""

import os
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ["STGMM_QUICK"] = "1"
os.environ.setdefault("STGMM_OUT_DIR", tempfile.mkdtemp(prefix="stgmm_nbval_"))
