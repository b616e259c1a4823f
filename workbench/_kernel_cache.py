"""numba's disk cache for kernels that embed other kernels.

numba keys the cache of a function on its own file only. A function that calls kernels of other files carries
compiled copies of them: after any of those files changes (an update of the project), the cached machine code
would still run the old kernels. ``flush_if_changed`` keeps a digest of every source involved beside the cache
and empties the cache of the given functions when it differs, before their first use.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType


def flush_if_changed(functions: tuple, sources: tuple[ModuleType | str, ...], stamp_name: str) -> None:
    """Empty the disk cache of ``functions`` (numba dispatchers of one module) when the digest of ``sources``
    (modules, or file paths) differs from the one recorded as ``stamp_name`` beside that cache."""
    digest = hashlib.sha256()
    for src in sources:
        digest.update(Path(src if isinstance(src, str) else src.__file__).read_bytes())
    stamp = Path(functions[0]._cache._cache_path) / stamp_name
    try:
        if stamp.read_text() == digest.hexdigest():
            return
    except OSError:
        pass
    for fn in functions:
        fn._cache.flush()
    try:
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only cache directory: numba then caches elsewhere or not at all
        pass
