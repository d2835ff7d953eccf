"""Compiled bond graph kernels: build the C of :mod:`units.bondgraph.ccode`, load it, step it.

A kernel's shared library is named by the content hash of its C text and the compiler
flags, and looked up in this order (docs/architecture.md):

1. ``units/bondgraph/_native/`` beside this file: where ``cranesim build`` puts the
   libraries of a unit's default circuits, so an FMU carries them in its resources;
2. ``$CRANESIM_CACHE/native`` (or ``~/.cache/cranesim/native``): libraries compiled on
   first use, e.g. for a circuit whose parameters differ from the defaults.

Without a library and without a compiler (``$CC``, else ``cc`` or ``gcc`` on PATH),
:func:`make_stepper` falls back to the Python kernel and says so in one line
(:class:`CompilerMissing`). The step loop calls the library through ctypes over buffers
allocated once: the inputs are copied in, the outputs read out, nothing else is created.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from units.bondgraph.cache import BoundedCache
from units.bondgraph.ccode import ABI_VERSION, c_source
from units.bondgraph.codegen import CompiledModel, PowerBalance
from units.bondgraph.errors import BondGraphError, IntegrationError
from units.bondgraph.integrate import Stepper, atol_vector

CFLAGS = ("-O2", "-Wall", "-Werror", "-fPIC", "-shared", "-fno-math-errno")
"""Compiler flags: warnings are errors, so generated code that any warning flags never loads.
``-fno-math-errno`` lets sqrt compile to one instruction; it changes no result."""

KERNELS = ("c", "python")
C_ATOL_SCALE = 0.01
"""The C kernel integrates with every absolute tolerance the elements declare times this.

Measured on hydraulic_lift.yaml (100 s, against two tight references, Rodas3 and restarted
VODE, which agree to 1.1e-5 of each signal's range): at the declared tolerances (10 Pa for
a pressure) the trapped low-pressure lines of the slew drift by 1.0 % of their range, at
1/100 of them by 1e-4, for about the same cost per step (the 1 ms macro step, not the error
test, limits the internal steps of the one-step method most of the time)."""
PREBUILT_DIR = Path(__file__).resolve().parent / "_native"
COMPILE_CACHE_SIZE = 16
"""Compiled models, C texts and loaded kernels kept per process (least recently used go first)."""


class NativeBuildError(BondGraphError):
    """The compiler rejected a generated translation unit (its message is in the exception)."""


class CompilerMissing(NativeBuildError):
    """No C compiler was found: callers fall back to the Python kernel."""


def find_compiler() -> str | None:
    """The C compiler to use: ``$CC`` when set (and nothing if it does not exist), else cc or gcc."""
    cc = os.environ.get("CC")
    if cc is not None:
        return shutil.which(cc)
    return shutil.which("cc") or shutil.which("gcc")


def native_cache_dir() -> Path:
    env = os.environ.get("CRANESIM_CACHE")
    if env:
        return Path(env) / "native"
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "cranesim" / "native"


def source_digest(source: str) -> str:
    """Content hash naming a kernel's library (the C text and the compiler flags decide it)."""
    return hashlib.sha256((" ".join(CFLAGS) + "\0" + source).encode()).hexdigest()[:20]


def library_name(model: Any) -> str:
    return f"{_ident(model.name)}-{source_digest(model_c_source(model))}.so"


def _ident(name: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in name)


_SOURCES: dict[int, tuple[CompiledModel, str]] = BoundedCache(COMPILE_CACHE_SIZE)


def model_c_source(model: Any) -> str:
    """The C text of ``model`` (generated once per compiled model).

    Anything with a ``name`` and a ``c_text()`` (a unit's whole program,
    :class:`units.hydraulics.native_unit.UnitProgram`) is built and named the same way.
    """
    c_text = getattr(model, "c_text", None)
    if c_text is not None:
        return c_text()
    hit = _SOURCES.get(id(model))
    if hit is None or hit[0] is not model:
        hit = _SOURCES[id(model)] = (model, c_source(model))
    return hit[1]


def compile_library(source: str, dest: Path, compiler: str | None = None) -> Path:
    """Compile ``source`` into the shared library ``dest`` (atomically: concurrent builders are safe)."""
    cc = compiler or find_compiler()
    if cc is None:
        raise CompilerMissing("no C compiler (cc/gcc, or $CC) found")
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cranesim_cc_") as tmp:
        src = Path(tmp) / (dest.stem + ".c")
        src.write_text(source, encoding="utf-8")
        out = Path(tmp) / dest.name
        proc = subprocess.run([cc, *CFLAGS, "-o", str(out), str(src), "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise NativeBuildError(f"{cc} rejected the generated C of {dest.stem}:\n{proc.stderr.strip()[-4000:]}")
        partial = dest.with_suffix(f".{os.getpid()}.partial")
        shutil.copy2(out, partial)
        os.replace(partial, dest)
    return dest


_D = ctypes.POINTER(ctypes.c_double)


class NativeKernel:
    """A loaded kernel library: the generated functions of one circuit, called over ctypes."""

    def __init__(self, model: CompiledModel, path: Path) -> None:
        lib = ctypes.CDLL(str(path))
        dims = (ctypes.c_int * 4)()
        lib.cs_dims(dims)
        expected = (model.n_states, len(model.input_names), len(model.output_names), ABI_VERSION)
        if tuple(dims) != expected:
            raise NativeBuildError(f"{path}: library has (states, inputs, outputs, abi) {tuple(dims)}, "
                                   f"{model.name} needs {expected}")
        self.model = model
        self.path = path
        self.lib = lib
        for fn in ("cs_rhs", "cs_jac", "cs_outputs", "cs_power"):
            getattr(lib, fn).argtypes = [_D, _D, _D]
            getattr(lib, fn).restype = ctypes.c_int
        # the step call takes its buffers as plain addresses: ctypes converts an int to void*
        # in half the time it checks an array against POINTER(c_double) (1.6 against 3.0 us)
        lib.cs_step.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p, ctypes.c_double,
                                ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
        lib.cs_step.restype = ctypes.c_int
        self.nx, self.nu, self.ny = expected[:3]

    def _arrays(self, x: Sequence[float], u: Sequence[float]) -> tuple[Any, Any]:
        xa = (ctypes.c_double * max(self.nx, 1))(*[float(v) for v in x])
        ua = (ctypes.c_double * max(self.nu, 1))(*[float(v) for v in u])
        return xa, ua

    def rhs(self, x: Sequence[float], u: Sequence[float]) -> list[float]:
        xa, ua = self._arrays(x, u)
        out = (ctypes.c_double * max(self.nx, 1))()
        self.lib.cs_rhs(xa, ua, out)
        return list(out)[:self.nx]

    def jacobian(self, x: Sequence[float], u: Sequence[float]) -> np.ndarray:
        """``d rhs_i / d x_j`` as an (n, n) array, from the generated analytic Jacobian."""
        xa, ua = self._arrays(x, u)
        out = (ctypes.c_double * max(self.nx * self.nx, 1))()
        self.lib.cs_jac(xa, ua, out)
        return np.array(list(out)[:self.nx * self.nx]).reshape(self.nx, self.nx)

    def outputs(self, x: Sequence[float], u: Sequence[float]) -> list[float]:
        xa, ua = self._arrays(x, u)
        out = (ctypes.c_double * max(self.ny, 1))()
        self.lib.cs_outputs(xa, ua, out)
        return list(out)[:self.ny]

    def power_balance(self, x: Sequence[float], u: Sequence[float]) -> PowerBalance:
        xa, ua = self._arrays(x, u)
        out = (ctypes.c_double * 3)()
        self.lib.cs_power(xa, ua, out)
        return PowerBalance(out[0], out[1], out[2])


_KERNELS: dict[str, NativeKernel] = BoundedCache(COMPILE_CACHE_SIZE)


def load_kernel(model: CompiledModel) -> NativeKernel:
    """The loaded kernel of ``model`` (compiled first if needed; one load per library and process).

    A library that does not load (built on a machine of another kind, e.g. an FMU carried to
    an older system) is passed over: the next place is tried, and at last it is compiled
    into the cache here.
    """
    for path in _library_candidates(model):
        try:
            return _loaded(model, path)
        except OSError:
            continue
    return _loaded(model, compile_library(model_c_source(model), native_cache_dir() / library_name(model)))


def _library_candidates(model: Any) -> list[Path]:
    name = library_name(model)
    return [folder / name for folder in (PREBUILT_DIR, native_cache_dir()) if (folder / name).is_file()]


def load_library(program: Any) -> Path:
    """Path of a loadable library of ``program`` (prebuilt, cached, or compiled now into the cache).

    The same search as :func:`load_kernel`: a library that does not load here is passed over.
    """
    for path in _library_candidates(program):
        try:
            ctypes.CDLL(str(path))
            return path
        except OSError:
            continue
    return compile_library(model_c_source(program), native_cache_dir() / library_name(program))


def _loaded(model: CompiledModel, path: Path) -> NativeKernel:
    kernel = _KERNELS.get(str(path))
    if kernel is None or kernel.model is not model:
        kernel = _KERNELS[str(path)] = NativeKernel(model, path)
    return kernel


_ERRORS = {-1: "non-finite state", -2: "more internal steps than allowed", -3: "step size underflow"}


class NativeStepper:
    """:class:`~units.bondgraph.integrate.Stepper`'s interface over a compiled kernel (Rodas3 in C).

    Its whole state is (t, x, u, h): the step size the integrator proposes for its next
    internal step is saved and restored with the rest, so an FMU state round trip restores
    the run exactly and a get-state leaves it as it was (``exact_state``).
    """

    method = "rodas3-c"
    exact_state = True

    def __init__(self, model: CompiledModel, *, x0: Sequence[float] | None = None, t0: float = 0.0,
                 rtol: float = 1e-6, atol: float | Sequence[float] | dict[str, float] = 1e-9,
                 nsteps: int = 5000, kernel: NativeKernel | None = None, block: Any = None) -> None:
        self.model = model
        self.kernel = kernel or load_kernel(model)
        n, nu, ny = model.n_states, len(model.input_names), len(model.output_names)
        if block is None:
            self._xa = (ctypes.c_double * max(n, 1))()
            self._ua = (ctypes.c_double * max(nu, 1))()
            self._ha = (ctypes.c_double * 1)(0.0)
        else:
            # a unit's whole state (units.hydraulics.native_unit): x, u and h are its first slots
            self._xa = (ctypes.c_double * max(n, 1)).from_buffer(block, 0)
            self._ua = (ctypes.c_double * max(nu, 1)).from_buffer(block, 8 * n)
            self._ha = (ctypes.c_double * 1).from_buffer(block, 8 * (n + nu))
        self._in_block = block is not None
        self._ya = (ctypes.c_double * max(ny, 1))()
        self._atola = (ctypes.c_double * max(n, 1))(*atol_vector(model, atol).tolist())
        self._stats = (ctypes.c_long * 4)()
        self._rtol = float(rtol)
        self._nsteps = int(nsteps)
        self._step = self.kernel.lib.cs_step
        # addresses of the buffers, which live as long as this stepper
        self._addr = tuple(ctypes.addressof(a) for a in (self._xa, self._ua, self._ha, self._atola, self._stats,
                                                         self._ya))
        self._n = n
        self._nu = nu
        self._ny = ny
        self.t = float(t0)
        x = np.array(model.x0 if x0 is None else x0, dtype=float).reshape(-1)
        if x.shape != (n,):
            raise ValueError(f"{model.name}: x0 needs {n} values {list(model.state_names)}")
        self._xa[:n] = x.tolist()
        self._u: list[float] = [0.0] * nu

    @property
    def x(self) -> np.ndarray:
        return np.array(self._xa[:self._n], dtype=float)

    @property
    def u(self) -> list[float]:
        return self._ua[:self._nu] if self._in_block else list(self._u)

    def advance(self, h: float, u: Sequence[float] | np.ndarray | dict[str, float] | None = None) -> np.ndarray:
        """Integrate from ``t`` to ``t + h`` with inputs ``u`` held; returns the outputs at ``t + h``."""
        if u is None:
            uu = self._u
        elif isinstance(u, dict):
            uu = self.model.pack_inputs(u)
        else:
            uu = [float(v) for v in np.asarray(u, dtype=float).reshape(-1)]
        return np.array(self.advance_list(h, uu))

    def advance_list(self, h: float, u: list[float]) -> list[float]:
        """One step in one C call; ``u`` is kept as the inputs (the caller must not change it later)."""
        if not h > 0.0:
            raise ValueError(f"step size must be positive, got {h!r}")
        self._ua[:self._nu] = u
        px, pu, ph, patol, pstats, py = self._addr
        rc = self._step(px, pu, h, ph, self._rtol, patol, self._nsteps, pstats, py)
        if rc:
            self.fail(rc, h)
        self._u = u
        self.t += h
        return self._ya[:self._ny]

    def fail(self, rc: int, h: float) -> None:
        """Raise the integration error of return code ``rc`` for the step from :attr:`t` by ``h``."""
        raise IntegrationError(f"{self.model.name}: rodas3 (C) failed between t={self.t:g} and "
                               f"{self.t + h:g}: {_ERRORS.get(rc, f'code {rc}')}; state "
                               + ", ".join(f"{nm}={v:.6g}" for nm, v in zip(self.model.state_names,
                                                                             self._xa[:self._n], strict=True)))

    def outputs(self, u: Sequence[float] | None = None) -> np.ndarray:
        uu = list(u) if u is not None else self.u
        return np.array(self.kernel.outputs(self._xa[:self._n], uu))

    def reset(self, x: Sequence[float] | None = None, t: float | None = None) -> None:
        """Set time/state; the integrator's step size starts afresh (as a new run's does)."""
        if t is not None:
            self.t = float(t)
        if x is not None:
            xs = np.asarray(x, dtype=float).reshape(-1)
            if xs.shape != (self._n,):
                raise ValueError(f"{self.model.name}: x needs {self._n} values")
            self._xa[:self._n] = xs.tolist()
        self._ha[0] = 0.0

    def get_state(self) -> tuple[float, np.ndarray, list[float]]:
        """(t, x, u), as :class:`Stepper` gives them; with :attr:`h_next` all the next step depends on."""
        return self.t, self.x, list(self.u)

    @property
    def h_next(self) -> float:
        """The step size the integrator proposes for its next internal step (0: not yet chosen)."""
        return float(self._ha[0])

    @h_next.setter
    def h_next(self, value: float) -> None:
        self._ha[0] = float(value)

    def set_state(self, state: Sequence[Any]) -> None:
        """Restore (t, x, u); a fourth entry restores :attr:`h_next` (else it starts afresh)."""
        t, x, u = state[0], state[1], state[2]
        self._u = [float(v) for v in u]
        if self._in_block:
            self._ua[:self._nu] = self._u
        self.reset(x, t)
        if len(state) > 3:
            self._ha[0] = float(state[3])

    def stats(self) -> dict[str, int]:
        s = self._stats
        return {"steps": int(s[0]), "rejected": int(s[1]), "rhs_evals": int(s[2]), "jacobians": int(s[3])}


def make_stepper(model: CompiledModel, kernel: str = "c", *, rtol: float = 1e-6, restart: bool = False,
                 atol_scale: float = 1.0, notes: list[str] | None = None) -> Stepper | NativeStepper:
    """A stepper on the chosen kernel: ``"c"`` (compiled, the default) or ``"python"`` (the reference).

    Without a compiler and without a prebuilt library the C kernel falls back to Python; the
    one-line reason is appended to ``notes`` (a unit logs it). ``restart`` applies to the
    Python kernel (:class:`~units.bondgraph.integrate.Stepper`); the C kernel's one-step
    method carries nothing across an input jump anyway. ``atol_scale`` multiplies the
    absolute tolerances the elements declare (the C kernel's are :data:`C_ATOL_SCALE` times
    tighter still).
    """
    atol = atol_vector(model, 1e-9) * float(atol_scale)
    if kernel == "python":
        return Stepper(model, rtol=rtol, atol=atol, restart=restart)
    if kernel != "c":
        raise ValueError(f"unknown kernel {kernel!r}; choose one of {KERNELS}")
    try:
        return NativeStepper(model, rtol=rtol, atol=atol * C_ATOL_SCALE)
    except CompilerMissing as exc:
        if notes is not None:
            notes.append(f"{model.name}: {exc}: using the Python kernel")
        return Stepper(model, rtol=rtol, atol=atol, restart=restart)
