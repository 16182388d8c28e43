"""Model parameters as frozen, validated dataclasses.

Units follow the paper's simulation section (Hoggarth, Illing, Weeks, Dalnoki-Veress, "Clogging of
cohesive particles in a two-dimensional hopper"): lengths in the mean droplet radius R = 1 (so the
diameter d = 2 and ``w/d = 3`` means an opening w = 6), forces in units where the contact spring
constant is f0, and time in simulation units (the droplet push-apart time is t0 = B R / f0 = 0.1
with the paper's f0 = 10, B = 1).

Every value is validated in ``__post_init__``; a bad value raises :class:`ValueError` naming the
parameter and its allowed range before any work starts. Derived quantities (t0, the opening w, the
absolute time step, the tilt angle) are properties, never stored, so they cannot drift from the
values they derive from.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import numpy as np

from .calibrations import CALIBRATIONS, DEFAULT_CALIBRATION
from .checks import InvalidTypeError, check_bool, check_choice, check_int, check_real
from .laws import CONTACT_LAW_CODES, WALL_LAW_CODES
from .tableaux import REGISTRY as INTEGRATOR_REGISTRY

#: the names of the registries (the tableaux and the wall laws are listed there, once)
INTEGRATORS = tuple(INTEGRATOR_REGISTRY)
#: the velocity solvers' names (``Numerics.solver``); the solvers themselves are built by name in
#: :data:`cohesive_hopper.engine.velocity.REGISTRY`, which implements exactly these (a test holds
#: them equal): the names are what the model is, the solvers how the engine moves
SOLVERS = ("exact", "lagged", "jacobi", "none")
WALL_LAWS = tuple(WALL_LAW_CODES)
CONTACT_LAWS = tuple(CONTACT_LAW_CODES)
#: field metadata of a parameter added after stores were written: :meth:`Params.to_dict` leaves
#: it out while it has its default, so the point keys of the trials stored before it stay the
#: same (their runs had that default); any other value is in the dict, and in the key
KEYED_WHEN_SET = {"keyed_when_set": True}
#: allowed mean radius R: it is the length unit (1), other lengths are given in units of it
RADIUS_RANGE = (0.1, 10.0)
#: smallest time step (numerics.dt, settle_dt) in units of t0
DT_MIN = 1e-6
PLACEMENTS = ("random", "rows")
#: smallest surface gap the placements leave between droplets and to the walls [R]
PLACEMENT_GAP = 0.02


def _set(obj: Any, name: str, value: Any) -> None:
    """Store the normalised value on a frozen dataclass (``3`` -> ``3.0``, numpy -> Python),
    so that equal values give equal fields, equal JSON and one canonical key."""
    object.__setattr__(obj, name, value)


def _real(obj: Any, name: str, lo: float | None = None, hi: float | None = None, **kw: Any) -> None:
    _set(obj, name, check_real(name, getattr(obj, name), lo, hi, **kw))


def g_from_tilt(tilt_deg: Any, g_max: float) -> Any:
    """Effective gravity of a chamber tilted by ``tilt_deg`` degrees: g_s = g_max sin(theta).

    The one place the tilt -> g_s map is written (the Gymnasium env, the interactive program and
    :meth:`Gravity.from_tilt` call it). Works on floats and on numpy arrays [deg] -> [g units].
    """
    if np.ndim(tilt_deg) == 0:
        return g_max * math.sin(math.radians(tilt_deg))
    return g_max * np.sin(np.radians(tilt_deg))


@dataclass(frozen=True)
class Droplets:
    """The droplet population.

    Attributes:
        n: number of droplets [-]; the paper uses 190.
        radius: mean radius R [length unit]; 1 by definition of the unit.
        polydispersity: relative standard deviation of the radii [-]. Radii are drawn from a
            Gaussian clipped at +-3 sigma and rescaled so their mean is exactly ``radius``.
            The paper uses 0.01.
    """

    n: int = 190
    radius: float = 1.0
    polydispersity: float = 0.01

    def __post_init__(self) -> None:
        _set(self, "n", check_int("n", self.n, 1, 100_000))
        # R is the length unit: the other lengths (a, wall_clamp, skin, channel...) are set in
        # units of R = 1, so a radius far from 1 is a different model, not a rescaling
        _real(self, "radius", RADIUS_RANGE[0], RADIUS_RANGE[1])
        _real(self, "polydispersity", 0.0, 0.3)


@dataclass(frozen=True)
class Interactions:
    """Contact, depletion and viscous interactions.

    Attributes:
        f0: contact spring constant [force unit]; Durian repulsion
            F = f0 (1/d_ij - 1/(R_i + R_j)) r_ij. Paper: 10.
        b: contact viscosity, droplet-droplet and droplet-wall [force * time / length]. Paper: 1.
        c: plate drag coefficient; drag on droplet i is -c R_i^2 v_i. Paper: B = 1.
        phi_c: effective micelle volume fraction [-], the cohesion strength. Paper: 7.5e-5 ... 2e-4.
        a: micelle radius [R]; sets the depletion range 2a.
        kT: thermal energy [force * length]; with ``a`` it sets the osmotic pressure
            Pi = phi_c kT / (4/3 pi a^3).
        wall_law: droplet-wall repulsion for centre-to-wall distance s < R_i: ``"durian"``
            F = f0 (1/s - 1/R_i) (the original code's form, s clamped at ``wall_clamp``), or
            ``"linear"`` F = f0 (1 - s/R_i). Both have stiffness f0/R at contact.
        wall_clamp: smallest centre-to-wall distance used by the durian wall law [R].
        wall_attraction: whether walls attract droplets by depletion (spherical-cap overlap with
            the wall's excluded slab of thickness a).
        visc_range: viscous coupling acts between droplets with centre distance
            < visc_range (R_i + R_j), and with a wall for s < visc_range R_i (original code: 1.1).
        contact_law: the droplet-droplet contact repulsion for r < R_i + R_j, a member of the
            soft-sphere family F = f0 (1 - r / (R_i + R_j))^(alpha - 1) along the centre line,
            by name (:data:`CONTACT_LAWS`, the laws of
            :data:`cohesive_hopper.model.laws.CONTACT_LAW_CODES`); ``"durian"`` (alpha = 2,
            Durian's bubble model) is the paper's; ``"hertz"`` (alpha = 5/2) gives
            F = f0 (1 - r / (R_i + R_j))^(3/2). The depletion calibrations and the cohesive
            length (F_c at the equilibrium overlap) are read with the Durian law, whatever this
            is. Left out of :meth:`Params.to_dict` while it is the default, so the stored keys
            of earlier runs stay valid.
        calibration: name of the depletion calibration (a, kT and the reading of F_c) in
            :data:`cohesive_hopper.model.cohesion.CALIBRATIONS`, or ``"custom"`` for any other
            a, kT. A named calibration fixes a and kT: other values are refused, so a stored trial's
            parameters always say which calibration ran (select one with
            :func:`cohesive_hopper.model.cohesion.use_calibration`).

    The defaults a = 0.046, kT = 0.42 (calibration ``"table2-diameter-equilibrium"``) make the
    depletion force at the equilibrium overlap of a free pair reproduce the paper's Supplemental
    Table 2 (right) when its delta is read in units of the diameter d (see
    :mod:`cohesive_hopper.model.cohesion`).
    """

    f0: float = 10.0
    b: float = 1.0
    c: float = 1.0
    phi_c: float = 1e-4
    a: float = 0.046
    kT: float = 0.42
    wall_law: str = "durian"
    wall_clamp: float = 0.01
    wall_attraction: bool = True
    visc_range: float = 1.1
    calibration: str = DEFAULT_CALIBRATION
    contact_law: str = field(default="durian", metadata=KEYED_WHEN_SET)

    def __post_init__(self) -> None:
        _real(self, "f0", 0.0, None, lo_open=True)
        _real(self, "b", 0.0, None)
        _real(self, "c", 0.0, None, lo_open=True)
        _real(self, "phi_c", 0.0, 0.1)
        _real(self, "a", 0.0, 0.5, lo_open=True)
        _real(self, "kT", 0.0, None)
        check_choice("wall_law", self.wall_law, WALL_LAWS)
        check_choice("contact_law", self.contact_law, CONTACT_LAWS)
        _real(self, "wall_clamp", 0.0, 0.5, lo_open=True)
        _set(self, "wall_attraction", check_bool("wall_attraction", self.wall_attraction))
        _real(self, "visc_range", 1.0, 2.0)
        check_choice("calibration", self.calibration, (*CALIBRATIONS, "custom"))
        if self.calibration != "custom":
            cal = CALIBRATIONS[self.calibration]
            if (self.a, self.kT) != (cal.a, cal.kT):
                raise ValueError(
                    f"calibration {self.calibration!r} fixes a = {cal.a}, kT = {cal.kT}; got "
                    f"a = {self.a!r}, kT = {self.kT!r} (set calibration='custom' for other values)"
                )

    @property
    def osmotic_pressure(self) -> float:
        """Pi = phi_c kT / ((4/3) pi a^3) [force / length^2]."""
        return self.phi_c * self.kT / (4.0 / 3.0 * math.pi * self.a**3)


@dataclass(frozen=True)
class Hopper:
    """Hopper geometry: two straight walls forming a V with an opening at the bottom.

    The exit corners sit at (+-w/2, 0); the slanted walls rise from them at ``wall_angle_deg``
    above the horizontal; vertical channel walls x = +-w/2 continue below the exit down to
    y = -channel_length, where droplets are removed.

    Attributes:
        w_over_d: opening w over the mean droplet diameter d = 2R [-]. Paper: 1.75 ... 6.
        wall_angle_deg: angle of each wall above the horizontal [degrees]. Paper: 45.
        height: height of the slanted walls above the exit [R]; ``None`` sizes them to hold the
            droplets at a loose random packing (see :meth:`Params.wall_height`).
        channel_length: length of the vertical channel below the exit [R]; droplets below
            y = -channel_length are removed (original code: 10).
    """

    w_over_d: float = 3.0
    wall_angle_deg: float = 45.0
    height: float | None = None
    channel_length: float = 10.0

    def __post_init__(self) -> None:
        _real(self, "w_over_d", 0.5, 100.0, lo_open=True)
        _real(self, "wall_angle_deg", 10.0, 90.0, hi_open=True)
        if self.height is not None:  # the lower bound that holds the droplets: Params
            _real(self, "height", 1.0, None)
        _real(self, "channel_length", 2.0, 1000.0)


@dataclass(frozen=True)
class Gravity:
    """Effective gravity along the hopper axis (toward the exit, -y).

    In the experiment the chamber tilt theta sets the in-plane driving, g_s = g_max sin(theta).

    Attributes:
        g_s: effective gravity [length / time^2 in simulation units]; weight of droplet i is
            g_s R_i^3 (unit-mass unit sphere, rho = 3 / (4 pi)). Paper: 0.005 ... 0.03.
        g_max: g_s at a tilt of 90 degrees (for the tilt <-> g_s mapping only).
    """

    g_s: float = 0.01
    g_max: float = 0.04

    def __post_init__(self) -> None:
        _real(self, "g_s", 0.0, 10.0, lo_open=True)
        _real(self, "g_max", 0.0, 10.0, lo_open=True)
        if self.g_s > self.g_max:
            raise ValueError(f"g_s must lie in (0, g_max = {self.g_max}], got {self.g_s!r}")

    @classmethod
    def from_tilt(cls, tilt_deg: float, g_max: float = 0.04) -> Gravity:
        """Gravity for a chamber tilted by ``tilt_deg`` degrees: g_s = g_max sin(theta)."""
        tilt_deg = check_real("tilt_deg", tilt_deg, 0.0, 90.0, lo_open=True)
        g_max = check_real("g_max", g_max, 0.0, 10.0, lo_open=True)
        return cls(g_s=float(g_from_tilt(tilt_deg, g_max)), g_max=g_max)

    @property
    def tilt_deg(self) -> float:
        """The tilt angle theta = asin(g_s / g_max) [degrees]."""
        return math.degrees(math.asin(min(1.0, self.g_s / self.g_max)))


@dataclass(frozen=True)
class Protocol:
    """The trial protocol: settle with the exit closed, open, discharge until empty or clogged.

    Speeds are in units of the current g_s (an isolated droplet falls at g_s R).

    Attributes:
        settle_speed: the exit opens once every droplet above the exit moves slower than
            settle_speed * g_s (original code: 0.01 on |v_y|; here on |v|).
        clog_speed: a clog is declared when every droplet above the exit moves slower than
            clog_speed * g_s. The paper's 1e-12 at g_s = 0.01 is 1e-10 here.
        max_time: simulated-time cap of one trial (settling plus discharge) [time]; a trial
            that reaches it ends with status ``"timeout"``. With a fixed-step integrator it
            must exceed one check interval, check_every * (settle_dt, else dt) * t0 (checked by
            :class:`Params`, which knows the step): the exit opens at a check at the earliest,
            so a trial capped by the first check can only time out.
        check_every: the settle / clog / empty criteria are evaluated every this many steps.
        fill_fraction: area fraction of the region the droplets are placed in at random.
        placement: initial placement (:mod:`cohesive_hopper.model.geometry`): ``"random"``, random
            sequential addition at ``fill_fraction``; ``"rows"``, jittered rows from the bottom
            (the original code's, with ``floor_height`` 0.5).
        row_pitch: distance between neighbouring row slots, in x and in y [R] (original: 2.3).
            With ``"rows"`` it must satisfy row_pitch - row_jitter >= 2 R_max + 0.02.
        row_jitter: half-width of the uniform jitter of each row slot, in x and in y [R]
            (original: 0.15).
        floor_height: height of the temporary floor that closes the exit while the droplets
            settle [R]; 0 joins the exit corners, the original code used 0.5.
    """

    settle_speed: float = 0.01
    clog_speed: float = 1e-10
    max_time: float = 1e6
    check_every: int = 50
    fill_fraction: float = 0.35
    placement: str = "random"
    row_pitch: float = 2.3
    row_jitter: float = 0.15
    floor_height: float = 0.0

    def __post_init__(self) -> None:
        _real(self, "settle_speed", 0.0, 1.0, lo_open=True)
        _real(self, "clog_speed", 0.0, 1.0, lo_open=True)
        _real(self, "max_time", 0.0, None, lo_open=True)
        _set(self, "check_every", check_int("check_every", self.check_every, 1, 100_000))
        _real(self, "fill_fraction", 0.01, 0.6)
        check_choice("placement", self.placement, PLACEMENTS)
        _real(self, "row_pitch", 2.0, 10.0)
        _real(self, "row_jitter", 0.0, 1.0)
        _real(self, "floor_height", 0.0, 5.0)


@dataclass(frozen=True)
class Numerics:
    """Time integration and velocity solve.

    Attributes:
        integrator: the name of an explicit Runge-Kutta method, a tableau of
            :data:`cohesive_hopper.model.tableaux.REGISTRY` (:data:`INTEGRATORS`; the table of
            that module gives each one's order and stability limit): ``"rk4"`` (classical,
            order 4) is the paper's, ``"bs32"`` (Bogacki-Shampine 3(2)) the adaptive one.
        dt: time step in units of t0 = B R / f0 [-]. Paper: 0.1. For ``bs32`` it is the first
            step; later steps follow ``rtol``.
        solver: overdamped velocity solve (see :mod:`cohesive_hopper.engine.velocity`): ``"exact"``
            (warm-started conjugate gradients to ``cg_tol``), ``"lagged"`` (one Jacobi pass per
            force evaluation from the previous evaluation's velocities, as in the original code),
            ``"jacobi"`` (``sweeps`` warm-started Jacobi sweeps), ``"none"`` (no viscous coupling:
            a *different model*, v = F / (c R^2)).
        sweeps: Jacobi sweeps per evaluation for ``solver="jacobi"``.
        cg_tol: relative residual tolerance of the ``exact`` solve, |A v - F| <= cg_tol |F|.
        rtol: error tolerance per step of the adaptive integrator [length, relative to R].
        skin: Verlet-list skin [R]; the list is rebuilt when a droplet has moved > skin / 2.
        settle_dt: time step of the settling phase (exit closed) in units of t0; ``None``
            uses ``dt``. Settling only has to reach rest, so it may run near the stability
            limit (see :mod:`cohesive_hopper.engine.stability`).
    """

    integrator: str = "rk4"
    dt: float = 0.1
    solver: str = "lagged"
    sweeps: int = 3
    cg_tol: float = 1e-10
    rtol: float = 1e-6
    skin: float = 0.3
    settle_dt: float | None = None

    def __post_init__(self) -> None:
        check_choice("integrator", self.integrator, INTEGRATORS)
        # a step below DT_MIN t0 cannot be a choice of accuracy (the paper's is 0.1 t0): it
        # only makes time stand still in floating point (1e-320 t0 is a denormal)
        _real(self, "dt", DT_MIN, 100.0)
        check_choice("solver", self.solver, SOLVERS)
        _set(self, "sweeps", check_int("sweeps", self.sweeps, 1, 10_000))
        _real(self, "cg_tol", 0.0, 1e-2, lo_open=True)
        _real(self, "rtol", 0.0, 1.0, lo_open=True)
        _real(self, "skin", 0.0, 5.0, lo_open=True)
        if self.settle_dt is not None:
            _real(self, "settle_dt", DT_MIN, 100.0)


_SECTIONS = ("droplets", "interactions", "hopper", "gravity", "protocol", "numerics")


@dataclass(frozen=True)
class Params:
    """All parameters of one scene.

    Build one from a preset (:func:`cohesive_hopper.model.presets.paper`) and change fields with
    :meth:`updated`, which takes dotted names (``"interactions.phi_c"``) or unique short names
    (``phi_c``).
    """

    droplets: Droplets = field(default_factory=Droplets)
    interactions: Interactions = field(default_factory=Interactions)
    hopper: Hopper = field(default_factory=Hopper)
    gravity: Gravity = field(default_factory=Gravity)
    protocol: Protocol = field(default_factory=Protocol)
    numerics: Numerics = field(default_factory=Numerics)

    def __post_init__(self) -> None:
        for name, cls in zip(
            _SECTIONS, (Droplets, Interactions, Hopper, Gravity, Protocol, Numerics), strict=True
        ):
            if not isinstance(getattr(self, name), cls):
                got = type(getattr(self, name)).__name__
                raise InvalidTypeError(f"{name} must be a {cls.__name__}, got a {got}")
        r_max = self.r_max
        if self.opening <= 2 * r_max:
            raise ValueError(
                f"w_over_d must exceed the droplet size: opening w = {self.opening:.3g} must be "
                f"wider than the largest droplet diameter {2 * r_max:.3g}; allowed w_over_d > "
                f"{r_max / self.droplets.radius:.3g}"
            )
        h = self.hopper.height
        if h is not None and h < self.min_wall_height:
            # lower walls would let droplets placed above them leave the hopper sideways
            raise ValueError(
                f"height must be >= {self.min_wall_height:.4g} (the fill height of "
                f"{self.droplets.n} droplets at fill_fraction {self.protocol.fill_fraction:g} "
                f"plus one droplet diameter) or None (sized automatically), got {h!r}"
            )
        pr, num = self.protocol, self.numerics
        if not INTEGRATOR_REGISTRY[num.integrator].adaptive:
            # the criteria are evaluated every check_every steps: the first check (settling
            # steps) is the earliest the exit can open, so a cap at or before it leaves a trial
            # no way to end but a timeout. bs32's steps adapt: it has no interval to bound by
            name, step = (
                ("settle_dt", num.settle_dt) if num.settle_dt is not None else ("dt", num.dt)
            )
            first = pr.check_every * step * self.t0
            if not pr.max_time > first:
                raise ValueError(
                    f"max_time must be > check_every * {name} * t0 = {pr.check_every} * {step:g} "
                    f"* {self.t0:g} = {first:.6g}, the time of the protocol's first check (the "
                    f"earliest the exit can open: a trial capped by it can only time out); got "
                    f"{pr.max_time!r}"
                )
        if pr.placement == "rows" and pr.row_pitch - pr.row_jitter < 2 * r_max + PLACEMENT_GAP:
            # an unjittered slot must clear its jittered neighbours (see geometry.place_rows)
            raise ValueError(
                f"row_pitch - row_jitter must be >= 2 R_max + {PLACEMENT_GAP} = "
                f"{2 * r_max + PLACEMENT_GAP:.4g} for the rows placement, got row_pitch = "
                f"{pr.row_pitch!r}, row_jitter = {pr.row_jitter!r}"
            )

    # -- derived values -------------------------------------------------------------------
    @property
    def t0(self) -> float:
        """Push-apart time t0 = B R / f0 [time], with B the plate drag c (the paper's B = 1 is
        both c and the contact viscosity b)."""
        return self.interactions.c * self.droplets.radius / self.interactions.f0

    @property
    def dt(self) -> float:
        """Absolute time step dt = numerics.dt * t0 [time]."""
        return self.numerics.dt * self.t0

    @property
    def opening(self) -> float:
        """Opening w = w_over_d * 2 R [length]."""
        return self.hopper.w_over_d * 2.0 * self.droplets.radius

    @property
    def r_max(self) -> float:
        """Largest droplet radius R (1 + 3 sigma) [length] (radii are clipped at 3 sigma)."""
        return self.droplets.radius * (1 + 3 * self.droplets.polydispersity)

    @property
    def fill_height(self) -> float:
        """Height H of the hopper region whose area holds the droplets at ``fill_fraction``.

        The region between the walls from y = 0 to H has area w H + H^2 / tan(alpha); the
        droplets cover N pi R^2 <1 + sigma^2> / fill_fraction of it [length]."""
        d = self.droplets
        area = d.n * math.pi * d.radius**2 * (1 + d.polydispersity**2) / self.protocol.fill_fraction
        w = self.opening
        k = 1.0 / math.tan(math.radians(self.hopper.wall_angle_deg))
        return (-w + math.sqrt(w * w + 4 * k * area)) / (2 * k) + d.radius

    @property
    def min_wall_height(self) -> float:
        """Lowest slanted walls that hold the initial packing [length]: the fill height plus
        one largest droplet diameter (placement keeps centres below ``fill_height``)."""
        return self.fill_height + 2.0 * self.r_max

    @property
    def wall_height(self) -> float:
        """Height of the slanted walls [length]: given, or room for the droplets placed at
        ``protocol.fill_fraction`` plus 20 % headroom."""
        if self.hopper.height is not None:
            return self.hopper.height
        return 1.2 * self.fill_height + 4.0 * self.droplets.radius

    # -- updating -----------------------------------------------------------------------
    @staticmethod
    def field_names() -> dict[str, str]:
        """Map each unique short field name to its dotted name (phi_c -> interactions.phi_c)."""
        out: dict[str, str] = {}
        seen: dict[str, int] = {}
        for sec, cls in zip(
            _SECTIONS, (Droplets, Interactions, Hopper, Gravity, Protocol, Numerics), strict=True
        ):
            for f in fields(cls):
                seen[f.name] = seen.get(f.name, 0) + 1
                out[f.name] = f"{sec}.{f.name}"
        return {k: v for k, v in out.items() if seen[k] == 1}

    def updated(self, changes: dict[str, Any] | None = None, **kwargs: Any) -> Params:
        """Return a copy with fields changed, e.g. ``p.updated(phi_c=2e-4, w_over_d=4)`` or
        ``p.updated({"numerics.dt": 0.5})``. Unknown names raise ValueError listing valid ones.
        """
        allc = dict(changes or {})
        allc.update(kwargs)
        short = self.field_names()
        per_section: dict[str, dict[str, Any]] = {}
        for key, value in allc.items():
            dotted = key if "." in key else short.get(key)
            if dotted is None:
                raise ValueError(
                    f"unknown parameter {key!r}; valid names: {', '.join(sorted(short))} "
                    f"(or dotted section.name)"
                )
            sec, name = dotted.split(".", 1)
            if sec not in _SECTIONS or name not in {f.name for f in fields(getattr(self, sec))}:
                raise ValueError(f"unknown parameter {key!r}; sections are {', '.join(_SECTIONS)}")
            per_section.setdefault(sec, {})[name] = value
        new = {
            sec: dataclasses.replace(getattr(self, sec), **ch) for sec, ch in per_section.items()
        }
        return dataclasses.replace(self, **new)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested plain dict of the fields (JSON-serialisable): all of them, except a field
        marked :data:`KEYED_WHEN_SET` while it has its default (the dict, and the store's point
        key made from it, are then those of the code before the field existed)."""
        out = dataclasses.asdict(self)
        for sec in _SECTIONS:
            for f in fields(getattr(self, sec)):
                if f.metadata.get("keyed_when_set") and f.default is not MISSING:
                    if out[sec][f.name] == f.default:
                        del out[sec][f.name]
        return out

    @classmethod
    def from_dict(cls, d: dict[str, dict[str, Any]]) -> Params:
        """Inverse of :meth:`to_dict`."""
        secs = dict(
            zip(
                _SECTIONS,
                (Droplets, Interactions, Hopper, Gravity, Protocol, Numerics),
                strict=True,
            )
        )
        if not isinstance(d, dict):
            raise InvalidTypeError(f"params must be a dict of sections, got {type(d).__name__}")
        bad = [k for k in d if k not in secs]
        if bad:
            raise ValueError(f"unknown section(s) {bad}; sections are {', '.join(_SECTIONS)}")
        out = {}
        for k, v in d.items():
            if not isinstance(v, dict):
                raise InvalidTypeError(f"{k} must be a dict of fields, got {type(v).__name__}")
            names = {f.name for f in fields(secs[k])}
            unknown = sorted(set(v) - names)
            if unknown:
                raise ValueError(f"unknown field(s) {unknown} in {k}; valid: {sorted(names)}")
            out[k] = secs[k](**v)
        return cls(**out)
