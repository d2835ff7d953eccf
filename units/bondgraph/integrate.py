"""One step interface for bond graph units: ``Stepper.advance(h, u)``.

A co-simulation master calls a unit every macro step with inputs held constant over the
step. The :class:`Stepper` keeps the integrator and its history alive between calls (a
restart every 1 ms would cost a fresh order-1 start each time) and never integrates past
the step end (the inputs change there), like CVODE's stop time.

Methods, all behind the same interface (solve_ivp style ``method=`` names):

``"lsoda"``     scipy ODEPACK LSODA (switches Adams/BDF by stiffness), kept alive, stop time = step end.
``"vode-bdf"``  scipy VODE in BDF mode with a finite-difference Jacobian, kept alive, same stop time.
``"trbdf2"``    our own TR-BDF2 (L-stable, 2nd order, Hosea & Shampine error estimate) on the
                generated right-hand side, simplified Newton with a reused Jacobian.
``"rk4"``       fixed-step explicit RK4 with ``substeps`` per call: non-stiff graphs only.

:data:`DEFAULT_METHOD` ``"vode-bdf"`` was chosen by measurement (``python
benchmarks/bondgraph_eval.py``, 1 ms steps, rtol 1e-6, shared 2-core machine, two runs):
per step on the 12-state hydraulic benchmark vode-bdf 53-67 us, lsoda 101-176 us,
trbdf2 160-186 us, rk4 (10 substeps, stable there) 166-223 us; on the 5-state winch
chain vode-bdf 11-17 us, lsoda 17-33 us, trbdf2 41-85 us, rk4 109-204 us. vode-bdf was
fastest everywhere; its error after 2 s of the hydraulic benchmark (1.3e-3 of the state,
see the benchmark output) sits between lsoda's 1.6e-2 and trbdf2's 3.9e-4.

Caveat measured while choosing: a multistep history carried across input jumps every
step costs accuracy (winch chain with the pressure changing every step, rtol 1e-6:
vode-bdf kept alive ends 3.7e-4 off, restarted at each input change 3.7e-5 off, for 1.8x
the cost). ``Stepper(restart=True)`` restarts on every input change.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.integrate import _ode as _scipy_ode
from scipy.integrate import ode

from units.bondgraph.codegen import CompiledModel
from units.bondgraph.errors import IntegrationError

DEFAULT_METHOD = "vode-bdf"
_VODE = getattr(_scipy_ode, "vode", None)  # the integrator class whose C call _ScipyOde may make directly


def _as_inputs(model: CompiledModel, u: Sequence[float] | np.ndarray | dict[str, float] | None) -> list[float]:
    if u is None:
        u = ()
    if isinstance(u, dict):
        return model.pack_inputs(u)
    if isinstance(u, np.ndarray):
        u = u.tolist()
    if isinstance(u, float | int):
        u = [float(u)]
    if len(u) != len(model.input_names):
        raise ValueError(f"{model.name}: expected {len(model.input_names)} inputs {list(model.input_names)}, "
                         f"got {len(u)}")
    return list(u)


class _ScipyOde:
    """scipy.integrate.ode (LSODA or VODE), one instance kept alive for the whole run.

    ``ode.integrate`` would normally step past the requested time and interpolate back,
    which in co-simulation uses the old inputs beyond the step end and then continues
    from there. ODEPACK's ITASK=4 with TCRIT (RWORK(1)) = step end forbids that. scipy
    exposes no argument for it, so the integrator's call arguments are set directly;
    if scipy's internals ever change shape, we fall back to a restart at every step
    (correct, slower) and warn once.
    """

    def __init__(self, model: CompiledModel, name: str, rtol: float, atol: float | Sequence[float],
                 max_step: float, first_step: float, nsteps: int) -> None:
        self.model = model
        self.ode = ode(model.rhs)
        opts: dict[str, Any] = dict(rtol=rtol, atol=atol, nsteps=nsteps, max_step=max_step, first_step=first_step)
        if name == "lsoda":
            self.ode.set_integrator("lsoda", **opts)
        else:
            self.ode.set_integrator("vode", method="bdf", with_jacobian=True, **opts)
        self.name = name
        self.tstop_supported = True
        self.restarts = 0
        self._counts = {"steps": 0, "rhs_evals": 0, "jacobians": 0}
        self._jac = lambda: None  # what ode.integrate passes without a Jacobian (VODE's mf 22 never calls it)
        self.direct_call = True
        """Call scipy's C VODE directly where its layout is the known one (see ``_bind_direct``)."""
        self._direct: tuple[Any, ...] | None = None

    def _set_tstop(self, t_end: float) -> bool:
        integ = self.ode._integrator
        args = getattr(integ, "call_args", None)
        rwork = getattr(integ, "rwork", None)
        if isinstance(args, list) and len(args) == 7 and isinstance(rwork, np.ndarray) and args[4] is rwork:
            args[2] = 4
            rwork[0] = t_end
            return True
        return False

    def _bind_direct(self) -> None:
        """Set up calling scipy's C VODE directly (``self._direct``), where its layout is the known one.

        ``ode.integrate`` costs a few microseconds per 1 ms step around a solver call that
        itself costs a few: the wrapper, the stop-time update and above all the
        ``warnings.catch_warnings`` its failure warning needs. The direct call makes the
        call ``vode.run`` makes (scipy 1.17's C wrapper, the solver state in
        ``state_doubles`` and ``state_ints``) and its bookkeeping, without the warning:
        results are bit-identical (tested against the generic path). Where the layout is
        another, ``_direct`` stays None and the generic path runs. ``integrator.reset``
        makes new work arrays, so this is redone after every ``set_initial_value``.
        """
        self._direct = None
        integ = self.ode._integrator
        if (not self.direct_call or self.name != "vode-bdf" or not self.tstop_supported or _VODE is None
                or type(integ) is not _VODE):
            return
        args = getattr(integ, "call_args", None)
        rwork = getattr(integ, "rwork", None)
        sd, si = getattr(integ, "state_doubles", None), getattr(integ, "state_ints", None)
        runner = getattr(integ, "runner", None)
        if (callable(runner) and isinstance(sd, np.ndarray) and isinstance(si, np.ndarray)
                and isinstance(args, list) and len(args) == 7 and isinstance(rwork, np.ndarray)
                and args[4] is rwork):
            args[2] = 4  # ITASK 4: stop at TCRIT = rwork[0], set per step
            self._direct = (runner, args, rwork, sd, si, integ)

    def _start(self, x: np.ndarray, t: float) -> None:
        self.ode.set_initial_value(x, t)
        self._bind_direct()

    def advance(self, t: float, x: np.ndarray, h: float, u: list[float]) -> np.ndarray:
        t_end = t + h
        direct = self._direct
        if direct is not None:
            runner, args, rwork, sd, si, integ = direct
            if integ.call_args is not args:  # restarted from outside (ode.set_initial_value): new arrays
                self._bind_direct()
                return self.advance(t, x, h, u)
            o = self.ode
            rwork[0] = t_end
            y, t_reached, istate = runner(o.f, self._jac, o._y, o.t, t_end, *args, (u,), o.jac_params, sd, si)
            o._y, o.t = y, t_reached
            integ.istate = istate
            if istate >= 0:
                args[3] = 2  # continue: keep the history (as vode.run does)
                integ.istate = 2
                # vode.run leaves success at 0 after a failure until the next restart, and the
                # generic path below then restarts: so does this one
                if integ.success == 1:
                    return y
            else:
                integ.success = 0
            return self._retry(t, x, t_end, u)
        self.ode.set_f_params(u)
        if self.tstop_supported and not self._set_tstop(t_end):
            self.tstop_supported = False
            warnings.warn("scipy ode internals changed: restarting the integrator every step", stacklevel=3)
        if not self.tstop_supported:
            self._bank()
            self._start(x, t)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # failures are reported below, by exception
            y = self.ode.integrate(t_end)
        if not self.ode.successful():
            return self._retry(t, x, t_end, u)
        return y

    def _retry(self, t: float, x: np.ndarray, t_end: float, u: list[float]) -> np.ndarray:
        # A multistep history built with the previous inputs can fail the error test
        # after an input jump, most often at tight tolerances. A restart from the
        # step's start (order 1, fresh step size) handles the jump: retry once.
        self.restarts += 1
        self._bank()
        self._start(x, t)
        self.ode.set_f_params(u)
        if self.tstop_supported:
            self._set_tstop(t_end)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # failures are reported below, by exception
            y = self.ode.integrate(t_end)
        if not self.ode.successful():
            istate = getattr(self.ode._integrator, "istate", None)
            msg = getattr(self.ode._integrator, "messages", {}).get(istate, f"istate={istate}")
            raise IntegrationError(f"{self.model.name}: {self.name} failed between t={t:g} and {t_end:g}: {msg}")
        return y

    def reset(self, t: float, x: np.ndarray) -> None:
        self._bank()
        self._start(x, t)

    def _current(self) -> dict[str, int]:
        iwork = getattr(self.ode._integrator, "iwork", None)
        if iwork is None or len(iwork) < 13:
            return {}
        # ODEPACK IWORK(11..13): steps, RHS evaluations, Jacobian evaluations since the last start
        return {"steps": int(iwork[10]), "rhs_evals": int(iwork[11]), "jacobians": int(iwork[12])}

    def _bank(self) -> None:
        """Keep the counters of the run being restarted (ODEPACK zeroes them)."""
        for k, v in self._current().items():
            self._counts[k] += v

    def stats(self) -> dict[str, int]:
        out = dict(self._counts)
        for k, v in self._current().items():
            out[k] += v
        out["restarts"] = self.restarts
        return out


class _TRBDF2:
    """TR-BDF2 with error control and simplified Newton.

    The iteration matrix ``W = I - d h J`` is the same for both stages; it is inverted
    (12x12 is small enough for an explicit inverse to be accurate) and kept while h is
    unchanged. The finite-difference Jacobian is kept while the inputs stay the same and
    Newton converges, and refreshed when the inputs change. One-step: nothing from before
    an input jump is carried across it, unlike the multistep methods.
    """

    g = 2.0 - math.sqrt(2.0)
    d = g / 2.0
    w = math.sqrt(2.0) / 4.0
    c1 = 1.0 / (g * (2.0 - g))
    c2 = -((1.0 - g) ** 2) / (g * (2.0 - g))

    def __init__(self, model: CompiledModel, rtol: float, atol: float | Sequence[float],
                 max_step: float, first_step: float, nsteps: int) -> None:
        self.model = model
        self.rtol = rtol
        self.atol = np.asarray(atol, dtype=float) * np.ones(model.n_states)
        self.max_step = max_step if max_step > 0 else math.inf
        self.first_step = first_step
        self.nsteps = nsteps
        self.n = model.n_states
        self.eye = np.eye(self.n)
        # Newton stop in units of the error tolerance (Hairer & Wanner's Radau5 choice):
        # loose tolerances allow 0.03, tight ones need the Newton error well below them
        self.newton_tol = max(10 * np.finfo(float).eps / rtol, min(0.03, math.sqrt(rtol)))
        self._stats = {"steps": 0, "rejected": 0, "rhs_evals": 0, "jacobians": 0, "factorizations": 0}
        self.reset(0.0, model.x0)

    def reset(self, t: float, x: np.ndarray) -> None:
        self.h: float | None = self.first_step or None
        self.J: np.ndarray | None = None
        self.Winv: np.ndarray | None = None
        self.W_h = 0.0
        self.J_fresh = False
        self._u_last: list[float] | None = None

    def _f(self, t: float, y: np.ndarray, u: list[float]) -> np.ndarray:
        self._stats["rhs_evals"] += 1
        return np.array(self.model.rhs(t, y, u))

    def _jacobian(self, t: float, y: np.ndarray, f0: np.ndarray, u: list[float]) -> None:
        J = np.empty((self.n, self.n))
        floor = self.atol / max(self.rtol, 1e-12)
        for j in range(self.n):
            dy = 1.49e-8 * max(abs(y[j]), floor[j], 1e-12)
            yp = y.copy()
            yp[j] += dy
            J[:, j] = (self._f(t, yp, u) - f0) / dy
        self.J = J
        self.J_fresh = True
        self.Winv = None
        self._stats["jacobians"] += 1

    def _wrms(self, v: np.ndarray, scale: np.ndarray) -> float:
        w = v / scale
        return math.sqrt(float(w.dot(w)) / self.n)  # np.mean costs 5x more on 12 elements

    def _newton(self, a: np.ndarray, z: np.ndarray, tz: float, hs: float, u: list[float],
                scale: np.ndarray) -> tuple[bool, np.ndarray, bool]:
        """Solve ``z - d hs f(z) = a``; returns (converged, z, slow)."""
        prev = None
        dh = self.d * hs
        for it in range(6):
            r = z - dh * self._f(tz, z, u) - a
            dz = self.Winv @ r  # type: ignore[operator]
            z = z - dz
            nrm = self._wrms(dz, scale)
            if not math.isfinite(nrm):
                return False, z, True
            if prev is not None:
                rate = nrm / prev if prev > 0 else 0.0
                if rate >= 0.9:
                    return False, z, True
            if nrm <= self.newton_tol:
                return True, z, it >= 3
            prev = nrm
        return False, z, True

    def advance(self, t: float, x: np.ndarray, h: float, u: list[float]) -> np.ndarray:
        t_end = t + h
        y = np.array(x, dtype=float)
        if self.n == 0:
            return y
        f0 = self._f(t, y, u)  # the inputs may have changed at the step boundary
        if u != self._u_last:
            # The Jacobian depends on the inputs (valve openings): a stale one also makes the
            # W^-1 filter below hide real errors (measured: a 0.8 bar error at rtol 1e-4).
            self.J = None
            self._u_last = list(u)
        if self.h is None:
            self.h = min(h, self.max_step)
        steps = 0
        while t_end - t > 1e-12 * max(1.0, abs(t_end)):
            steps += 1
            if steps > self.nsteps:
                raise IntegrationError(f"{self.model.name}: trbdf2 needed more than {self.nsteps} steps "
                                       f"in one advance at t={t:g}")
            # equal substeps filling the rest of the macro step: hs then repeats from one
            # macro step to the next and the inverse of W can be reused
            remaining = t_end - t
            hmax = min(self.h, self.max_step)
            hs = remaining / math.ceil(remaining / hmax * (1.0 - 1e-9))
            if self.J is None:
                self._jacobian(t, y, f0, u)
            # a W for a step within 5 % is still a good simplified-Newton matrix
            if self.Winv is None or abs(hs - self.W_h) > 0.05 * hs:
                self.Winv = np.linalg.inv(self.eye - self.d * hs * self.J)
                self.W_h = hs
                self._stats["factorizations"] += 1
            scale = self.atol + self.rtol * np.abs(y)
            a = y + self.d * hs * f0
            ok, z, slow1 = self._newton(a, y + self.g * hs * f0, t + self.g * hs, hs, u, scale)
            if ok:
                fz = (z - a) / (self.d * hs)
                b = self.c1 * z + self.c2 * y
                ok, y1, slow2 = self._newton(b, b + self.d * hs * fz, t + hs, hs, u, scale)
            if not ok:
                if not self.J_fresh:
                    self._jacobian(t, y, f0, u)  # stale Jacobian: refresh, retry the same step
                else:
                    self.h = hs * 0.25
                    self._stats["rejected"] += 1
                    if self.h < 1e-14 * max(1.0, abs(t)):
                        raise IntegrationError(f"{self.model.name}: trbdf2 step size underflow at t={t:g}")
                continue
            f1 = (y1 - b) / (self.d * hs)
            est = hs * ((1.0 - self.w) / 3.0 * f0 + (3.0 * self.w + 1.0) / 3.0 * fz + self.d / 3.0 * f1) - (y1 - y)
            # Hosea-Shampine filter: W^-1 keeps the estimate of stiff components bounded
            est = self.Winv @ est
            err = self._wrms(est, self.atol + self.rtol * np.maximum(np.abs(y), np.abs(y1)))
            if not math.isfinite(err):
                err = 1e6
            factor = 5.0 if err == 0.0 else 0.9 * err ** (-1.0 / 3.0)
            if err <= 1.0:
                t += hs
                y = y1
                f0 = f1
                self._stats["steps"] += 1
                self.J_fresh = False
                if slow1 or slow2:
                    self.J = None  # Newton converged slowly: refresh the Jacobian next step
                # only grow h clearly: every change of h costs a new inverse of W
                if factor > 1.5:
                    self.h = min(max(self.h, hs * min(factor, 5.0)), self.max_step)
            else:
                self._stats["rejected"] += 1
                self.h = hs * max(0.2, min(factor, 0.9))
        return y

    def stats(self) -> dict[str, int]:
        return dict(self._stats)


class _RK4:
    """Classic RK4 with a fixed number of substeps per call (explicit: non-stiff graphs only)."""

    def __init__(self, model: CompiledModel, substeps: int = 10) -> None:
        self.model = model
        self.substeps = int(substeps)
        self._stats = {"rhs_evals": 0}

    def reset(self, t: float, x: np.ndarray) -> None:
        pass

    def advance(self, t: float, x: np.ndarray, h: float, u: list[float]) -> np.ndarray:
        f = self.model.rhs
        y = np.array(x, dtype=float)
        dt = h / self.substeps
        for i in range(self.substeps):
            ti = t + i * dt
            k1 = np.array(f(ti, y, u))
            k2 = np.array(f(ti + 0.5 * dt, y + 0.5 * dt * k1, u))
            k3 = np.array(f(ti + 0.5 * dt, y + 0.5 * dt * k2, u))
            k4 = np.array(f(ti + dt, y + dt * k3, u))
            y = y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self._stats["rhs_evals"] += 4 * self.substeps
        return y

    def stats(self) -> dict[str, int]:
        return dict(self._stats)


def atol_vector(model: CompiledModel, atol: float | Sequence[float] | dict[str, float]) -> np.ndarray:
    """Per-state absolute tolerances from a scalar, a sequence or a dict (see :class:`Stepper`)."""
    n = model.n_states
    declared = getattr(model, "state_atol", np.full(n, np.nan))
    if isinstance(atol, dict):
        unknown = set(atol) - set(model.state_names)
        if unknown:
            raise ValueError(f"{model.name}: atol for unknown states {sorted(unknown)}")
        vec = np.where(np.isnan(declared), 1e-9, declared)
        for name, v in atol.items():
            vec[model.state_names.index(name)] = float(v)
        return vec
    if isinstance(atol, float | int):
        return np.where(np.isnan(declared), float(atol), declared)
    vec = np.asarray(atol, dtype=float).reshape(-1)
    if vec.shape != (n,):
        raise ValueError(f"{model.name}: atol needs {n} values")
    return vec


METHODS = ("lsoda", "vode-bdf", "trbdf2", "rk4")


class Stepper:
    """Advance a compiled bond graph in co-simulation steps.

    >>> s = Stepper(model)                      # default method, x0 from the graph
    >>> y = s.advance(1e-3, [p_ref])            # inputs held over [t, t + h]; returns outputs at t + h
    >>> s.t, s.x                                # time and state after the step

    ``rtol``/``atol`` are the integrator tolerances. ``atol`` may be a scalar (the default for
    states whose element declares no ``atol``), a sequence (one per state), or a dict
    ``{state name: atol}`` overriding single states (the rest as a scalar would);
    ``max_step``/``first_step`` (0 = integrator's choice), ``nsteps`` (internal steps per
    call before giving up) and, for ``"rk4"``, ``substeps``.

    ``restart``: restart the integrator whenever the inputs change (only the multistep
    methods carry history). A history carried across an input jump can cost accuracy; see
    the module docstring for the measured trade-off.
    """

    def __init__(self, model: CompiledModel, method: str = DEFAULT_METHOD, *, x0: Sequence[float] | None = None,
                 t0: float = 0.0, rtol: float = 1e-6, atol: float | Sequence[float] | dict[str, float] = 1e-9,
                 max_step: float = 0.0, first_step: float = 0.0, nsteps: int = 5000, substeps: int = 10,
                 restart: bool = False) -> None:
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")
        self.model = model
        self._n_states = model.n_states
        self.method = method
        self.restart = bool(restart)
        self.t = float(t0)
        self._x = np.array(model.x0 if x0 is None else x0, dtype=float).reshape(-1)
        if self._x.shape != (model.n_states,):
            raise ValueError(f"{model.name}: x0 needs {model.n_states} values {list(model.state_names)}")
        self._u: list[float] = [0.0] * len(model.input_names)
        atol = self._atol_vector(atol)
        self._impl: _ScipyOde | _TRBDF2 | _RK4
        if method in ("lsoda", "vode-bdf"):
            self._impl = _ScipyOde(model, method, rtol, atol, max_step, first_step, nsteps)
        elif method == "trbdf2":
            self._impl = _TRBDF2(model, rtol, atol, max_step, first_step, nsteps)
        else:
            self._impl = _RK4(model, substeps)
        self._impl.reset(self.t, self._x)

    def _atol_vector(self, atol: float | Sequence[float] | dict[str, float]) -> np.ndarray:
        return atol_vector(self.model, atol)

    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    @property
    def u(self) -> list[float]:
        return list(self._u)

    def advance(self, h: float, u: Sequence[float] | np.ndarray | dict[str, float] | None = None) -> np.ndarray:
        """Integrate from ``t`` to ``t + h`` with inputs ``u`` held; returns the outputs at ``t + h``."""
        if not h > 0.0:
            raise ValueError(f"step size must be positive, got {h!r}")
        uu = _as_inputs(self.model, u) if u is not None else self._u
        return np.array(self.advance_list(h, uu))

    def advance_list(self, h: float, u: list[float]) -> list[float]:
        """:meth:`advance` for a unit's step loop, the same integration without the conversions.

        ``u``: a list of floats in ``input_names`` order, which the stepper keeps as its
        inputs (the caller hands it over and must not change it later). Returns the outputs
        at ``t + h`` as a list.
        """
        if not h > 0.0:
            raise ValueError(f"step size must be positive, got {h!r}")
        if self._n_states:
            if self.restart and u != self._u:
                self._impl.reset(self.t, self._x)
            x = self._impl.advance(self.t, self._x, h, u)
            xl = x.tolist()
            if not math.isfinite(sum(xl)):  # any non-finite state makes the sum non-finite
                raise IntegrationError(f"{self.model.name}: non-finite state at t={self.t + h:g}: "
                                       + ", ".join(f"{n}={v}" for n, v in zip(self.model.state_names, xl,
                                                                                strict=True)))
            # a copy: the integrator may reuse its array, and a failed step restarts from this one
            self._x = x.copy()
        else:
            xl = self._x
        self._u = u
        t = self.t = self.t + h
        return self.model.outputs(t, xl, u)

    def outputs(self, u: Sequence[float] | None = None) -> np.ndarray:
        """Outputs at the current time and state (with ``u`` or the last inputs)."""
        uu = _as_inputs(self.model, u) if u is not None else self._u
        return np.array(self.model.outputs(self.t, self._x, uu))

    def reset(self, x: Sequence[float] | None = None, t: float | None = None) -> None:
        """Set time/state (e.g. FMU state restore); the integrator restarts from there."""
        if t is not None:
            self.t = float(t)
        if x is not None:
            self._x = np.array(x, dtype=float).reshape(-1)
        self._impl.reset(self.t, self._x)

    def get_state(self) -> tuple[float, np.ndarray, list[float]]:
        """(t, x, u): all a unit must save for rollback. Integrator history is not kept:
        a restore restarts it, which changes results within the tolerances only."""
        return self.t, self._x.copy(), list(self._u)

    def set_state(self, state: tuple[float, np.ndarray, list[float]]) -> None:
        t, x, u = state
        self._u = list(u)
        self.reset(x, t)

    def stats(self) -> dict[str, int]:
        """Integrator counters since creation (steps, rhs_evals, ...), where the method reports them."""
        return self._impl.stats()
