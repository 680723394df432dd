"""Whether a numba function would compile when called, asked without compiling it."""

from __future__ import annotations

__all__ = ["is_ready"]


def is_ready(dispatcher, args) -> bool:
    """Whether calling the numba `dispatcher` with `args` compiles nothing: compiled in this
    process, or in numba's on-disk cache for this machine (its index holds the signature under
    the key numba itself looks up, numba.core.caching.Cache._index_key). A numba without these
    internals answers True (the caller compiles, as without this check)."""
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        if sig in dispatcher.overloads:
            return True
        cache = dispatcher._cache
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # another numba: keep the old behaviour
        return True
