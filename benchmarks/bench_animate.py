"""Animation speed and size: ``kinetrack animate`` of a 60 s base run (120 frames), GIF and
MP4. Run with ``python benchmarks/bench_animate.py``. Target: under 6 s per file on the
2-core machine, start-up included.
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path

from _common import kinetrack_exe, warm_cache

TARGET_SECONDS = 6.0


def main() -> None:
    warm_cache()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".gif", ".mp4"):
            out = Path(tmp) / f"run{suffix}"
            command = [str(kinetrack_exe()), "animate", "--out", str(out), "--duration", "60"]
            start = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True)
            rows.append((suffix[1:], time.perf_counter() - start, out.stat().st_size / 1e6))
    print(f"\n{'format':<8} {'frames':>6} {'wall [s]':>9} {'size [MB]':>10}")
    for name, wall, size in rows:
        verdict = "met" if wall <= TARGET_SECONDS else "NOT met"
        print(f"{name:<8} {120:>6} {wall:>9.1f} {size:>10.2f}   target <= 6 s: {verdict}")


if __name__ == "__main__":
    main()
