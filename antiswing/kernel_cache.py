"""Where numba keeps the compiled kernels: one folder per version of the kernels' sources.

numba checks a cached kernel against the file that defines it, and nothing else. The plant,
the workbench's prediction and its fitting kernels compile in functions of other files
(sim/model.py, sim/integrator.py, sim/terms_kernel.py): a change there left the callers'
cached machine code in use, and a stale kernel ran without a word (a new load-force term that
did nothing until the cache was deleted by hand). The folder's name is a digest of every source
file of the rooms that hold kernels, so changed sources mean one cold compilation, never a
stale kernel. `NUMBA_CACHE_DIR`, when set, is the folder's parent; else the user's cache
folder (`$XDG_CACHE_HOME` or `~/.cache`, then `antiswing/numba`). Folders of other versions
stay until deleted (a few MB each).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

ROOMS = ("antiswing.sim", "antiswing.control", "antiswing.ident")   # kernels and their callees
PREFIX = "kernels-"


def sources_digest() -> str:
    """A digest of every Python source of ROOMS (names and contents, in a fixed order)."""
    digest = hashlib.sha256()
    for room in ROOMS:
        spec = importlib.util.find_spec(room)
        for folder in spec.submodule_search_locations or ():
            for path in sorted(Path(folder).rglob("*.py")):
                digest.update(str(path.relative_to(folder)).encode() + b"\0")
                digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def folder() -> str:
    """The cache folder of these sources (inside an inherited one: a daemon's workers and a
    test's processes are handed the folder their parent chose)."""
    name = PREFIX + sources_digest()
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given and Path(given).name == name:
        return given
    base = given or os.path.join(os.environ.get("XDG_CACHE_HOME")
                                 or os.path.join(os.path.expanduser("~"), ".cache"),
                                 "antiswing", "numba")
    return os.path.join(base, name)


def configure() -> None:
    """Point numba at folder(): through the environment before numba is imported (it reads
    NUMBA_CACHE_DIR then), through its config when something imported it first."""
    chosen = folder()
    os.environ["NUMBA_CACHE_DIR"] = chosen
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = chosen
