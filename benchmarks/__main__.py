"""``python -m benchmarks``: run every benchmark, then write the summary.

See :mod:`benchmarks.run_all` (``python -m benchmarks --help``).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run_all import main  # noqa: E402

sys.exit(main())
