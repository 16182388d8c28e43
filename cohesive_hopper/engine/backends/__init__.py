"""Engine backends, found by name: the one registry of the package.

Every backend builds a simulator for one :class:`~cohesive_hopper.model.params.Params` with the same
few methods (``init``, ``advance``; the contract is
:class:`cohesive_hopper.engine.backends.base.Backend`). The names:

* ``"numpy"``: the reference, plain NumPy, batched over trials;
* ``"numba"``: the same model compiled (extra ``fast``);
* ``"pymunk"``, ``"pymunk-batched"``: hard Chipmunk2D discs with depletion attraction, the
  cross-check (extra ``pymunk``);
* ``"auto"``: ``"numba"`` where numba imports, else ``"numpy"``.

Optional backends import their dependency only when built, and fail with an install hint. The
reference is imported here (it needs nothing beyond NumPy); the compiled and the pymunk backends
only when asked for, so importing the package never imports numba or pymunk.
"""

from __future__ import annotations

import importlib.util

from ...model.params import Params
from .base import Backend
from .numpy_backend import NumpySimulator

#: backend names (``"auto"`` resolves to one of the first two)
BACKENDS = ("numpy", "numba", "pymunk", "pymunk-batched")
#: every name :func:`make_simulator` accepts
BACKEND_NAMES = ("auto", *BACKENDS)

_EXTRA = {"numba": ("numba", "fast"), "pymunk": ("pymunk", "pymunk")}


def resolve_backend(name: str) -> str:
    """The concrete backend for ``name``: ``"auto"`` is ``"numba"`` where numba is installed,
    else ``"numpy"``; a known name is returned as is; anything else is a ValueError listing
    the names."""
    if name == "auto":
        return "numba" if importlib.util.find_spec("numba") is not None else "numpy"
    if not isinstance(name, str) or name not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKEND_NAMES)}; got {name!r}")
    return name


def available_backends() -> tuple[str, ...]:
    """The backends whose dependencies are installed here."""
    out = []
    for b in BACKENDS:
        dep = _EXTRA.get(b.split("-")[0])
        if dep is None or importlib.util.find_spec(dep[0]) is not None:
            out.append(b)
    return tuple(out)


def make_simulator(params: Params, backend: str = "numpy") -> Backend:
    """The simulator of ``backend`` (a name of :data:`BACKEND_NAMES`) for ``params``.

    Raises:
        ValueError: unknown backend name.
        ImportError: the backend's optional dependency is missing (the message says which
            extra installs it).
    """
    name = resolve_backend(backend)
    dep = _EXTRA.get(name.split("-")[0])
    if dep is not None and importlib.util.find_spec(dep[0]) is None:
        raise ImportError(
            f"backend {name!r} needs {dep[0]}; "
            f"install it with: pip install cohesive-hopper[{dep[1]}]"
        )
    if name == "numpy":
        return NumpySimulator(params)
    if name == "numba":
        from .numba_backend import NumbaSimulator

        return NumbaSimulator(params)
    from .pymunk import PymunkSimulator

    mode = "batched" if name == "pymunk-batched" else "callback"
    return PymunkSimulator(params, attraction=mode)
