"""Reading on-disk cache entries (meshes, visibility, routes): a damaged entry is a miss, never an error.

An entry a killed writer, a full disk or a copy cut short left damaged
(empty, truncated, not an archive) is removed with a :class:`CacheWarning`
and the caller rebuilds it; before this, a truncated ``.npz`` raised
``BadZipFile`` on every rerun.
"""

from __future__ import annotations

import warnings
import zipfile
from pathlib import Path
from typing import Callable, TypeVar

from leafnbv.errors import LeafnbvWarning

T = TypeVar("T")

DAMAGE = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile)
"""What numpy and zipfile raise on a cut-short or garbled ``.npy``/``.npz`` (and a missing archive member)."""


class CacheWarning(LeafnbvWarning):
    """A cache entry was damaged: it was removed and will be rebuilt."""


def read_entry(path: str | Path, read: Callable[[Path], T]) -> T | None:
    """``read(path)``, or None when the entry is missing or damaged (then removed, with a :class:`CacheWarning`).

    ``read`` may itself raise ``ValueError`` for an entry that loads but is not what was stored (a wrong
    shape); that too is damage.
    """
    path = Path(path)
    if not path.is_file():
        return None
    try:
        return read(path)
    except FileNotFoundError:  # removed in between (another process rebuilding it)
        return None
    except DAMAGE as exc:
        warnings.warn(CacheWarning(f"damaged cache entry {path} ({type(exc).__name__}: {exc}): discarded, "
                                   f"rebuilding it"), stacklevel=2)
        try:
            path.unlink(missing_ok=True)
        except OSError:  # a read-only cache: the entry stays, and is read around again next time
            pass
        return None
