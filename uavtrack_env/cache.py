"""Where the ``fast`` extra keeps numba's compiled code, and how to remove it.

numba's default (``cache=True``) writes next to the sources, into ``__pycache__`` of the installed
package: inside site-packages, where ``pip uninstall`` leaves it behind. uavtrack's compiled back end
(:mod:`uavtrack_env._numba`) writes instead to a user cache directory:

* ``$NUMBA_CACHE_DIR`` when the user set it (numba's own setting, honoured as numba does);
* else ``$UAVTRACK_CACHE_DIR/numba``, else ``$XDG_CACHE_HOME/uavtrack/numba``, else
  ``~/.cache/uavtrack/numba``.

Nothing here sets an environment variable or a numba option: the directory is given to uavtrack's
own compiled functions only (a cache locator per function). ``python -m uavtrack_env.cache`` prints the
directory and its size; ``--clear`` removes it (the next process recompiles, about 5-10 s).
"""

from __future__ import annotations

import argparse
import os
import shutil
from collections.abc import Sequence
from pathlib import Path


def cache_root() -> Path:
    """uavtrack's user cache directory: ``$UAVTRACK_CACHE_DIR``, ``$XDG_CACHE_HOME/uavtrack`` or
    ``~/.cache/uavtrack``."""
    if os.environ.get("UAVTRACK_CACHE_DIR"):
        return Path(os.environ["UAVTRACK_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "uavtrack"


def numba_cache_dir() -> Path:
    """Where the compiled back end is cached: ``$NUMBA_CACHE_DIR`` if set, else ``cache_root() / "numba"``."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]).expanduser()
    return cache_root() / "numba"


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) if path.is_dir() else 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m uavtrack_env.cache", description=__doc__.split("\n\n")[0])
    ap.add_argument("--clear", action="store_true", help="remove uavtrack's numba cache directory")
    a = ap.parse_args(argv)
    path = numba_cache_dir()
    if a.clear:
        if os.environ.get("NUMBA_CACHE_DIR"):
            print(f"{path} is $NUMBA_CACHE_DIR (numba's, maybe shared with other packages): not removed")
            return 1
        shutil.rmtree(path, ignore_errors=True)
        print(f"removed {path}")
        return 0
    print(f"{path}  ({_size(path) / 1e6:.1f} MB)" if path.is_dir() else f"{path}  (empty)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
