"""The one switch of the compiled kernels: numba compiles them unless ``WORKBENCH_NO_NUMBA`` is set (or numba is
missing); then every caller runs its numpy (or Python) reference form instead. Set it to run or measure those."""

from __future__ import annotations

import importlib
import importlib.util
import os
from types import ModuleType
from typing import Any, Callable

ENV = "WORKBENCH_NO_NUMBA"


def wanted() -> bool:
    """Whether compiled kernels are asked for (the environment does not switch them off)."""
    return not os.environ.get(ENV)


def available() -> bool:
    """Compiled kernels are asked for and numba is installed (found, not imported: importing it takes 0.3 s)."""
    return wanted() and importlib.util.find_spec("numba") is not None


def kernel_module(name: str) -> ModuleType | None:
    """The compiled kernel module ``name`` (importing it compiles its kernels, or loads numba's disk cache), or
    None when kernels are switched off or numba cannot be imported."""
    if not wanted():
        return None
    try:
        return importlib.import_module(name)
    except ImportError:  # numba missing: the reference forms run
        return None


def kernel_modules(*names: str) -> tuple[ModuleType | None, ...]:
    """``kernel_module`` of each name, all or none: one that cannot be imported turns them all off (kernels
    that work together run together)."""
    modules = tuple(kernel_module(n) for n in names)
    return modules if all(m is not None for m in modules) else (None,) * len(names)


def njit() -> Callable[..., Any] | None:
    """``numba.njit``, or None when kernels are switched off or numba cannot be imported."""
    if not wanted():
        return None
    try:
        from numba import njit as _njit
    except ImportError:
        return None
    return _njit
