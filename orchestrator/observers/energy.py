"""Energy bookkeeping on power bonds (Sadjina et al. 2017): the energy that the master's
sample-and-hold creates or destroys where two units exchange an effort and a flow.

Over a macro step the effort side sees the flow it was given (held) and produces its effort;
the flow side sees the held effort and produces its flow. With trapezoidal averages of
the outputs over the step:

    P_out(effort side) = mean(e_out) * f_held,   P_in(flow side) = e_held * mean(f_out)
    residual += dt * (P_out - P_in)

which is zero when the coupling is exact and O(dt) per unit time under sample-and-hold.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from orchestrator.engine.codegen import forget_with, register
from orchestrator.model.system import ResolvedBond

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution


@dataclass(slots=True)
class BondState:
    """One bond's slots in the buffers and, after :meth:`EnergyMonitor.sync`, its running sums
    (the monitor's generated update keeps them in closure variables while the run goes)."""

    bond: ResolvedBond
    e_out: tuple[Any, int]
    f_held: tuple[Any, int]
    f_out: tuple[Any, int]
    e_held: tuple[Any, int]
    residual: float = 0.0
    max_abs_residual: float = 0.0
    transferred: float = 0.0


class EnergyMonitor:
    """Observer accumulating the energy residual of every declared power bond."""

    def __init__(self, bonds: list[ResolvedBond]) -> None:
        self.bonds = bonds
        self.states: list[BondState] = []
        self._t = 0.0

    def _slot(self, execution: Execution, instance: str, variable: str, output: bool) -> tuple[Any, int]:
        rt = execution.by_name[instance]
        if output:
            execution.expose(instance, variable)
            buf, index = rt.out_index[variable]
        else:
            buf, index = rt.in_index[variable]
        # where the value lies in the block of memory its buffer is part of (for the ring copies)
        self._memory.append((buf.storage, buf.offset + index))
        return buf.values, index

    def start(self, execution: Execution) -> None:
        self.states = []
        self._memory: list[tuple[Any, int]] = []  # per bond: e_out, f_held, f_out, e_held
        for b in self.bonds:
            st = BondState(b, self._slot(execution, b.effort_side, b.effort_output, True),
                           self._slot(execution, b.effort_side, b.flow_input, False),
                           self._slot(execution, b.flow_side, b.flow_output, True),
                           self._slot(execution, b.flow_side, b.effort_input, False))
            self.states.append(st)
        self._t = execution.time
        # the master's clock (Execution.time_at), so that batched and per-step times agree bit for bit
        self._clock = (execution.clock_origin, execution.clock_step, execution.clock_scale)
        if getattr(execution, "codegen", True):
            self._update, self._estimate, self._read = self._compile(getattr(execution, "dump_generated", None))
        else:
            self._update, self._estimate, self._read = self._interpreted()

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        dt = time - self._t
        if dt <= 0:
            return
        self._t = time
        self._update(dt)

    def step_residuals(self, h: float) -> list[float]:
        """Each bond's |energy residual| over a step of h that the units just took (before
        :meth:`observe` has seen it): what a step-size controller weighs."""
        return self._estimate(h)

    def sync(self) -> None:
        """Copy the running sums into the :class:`BondState` objects."""
        for st, (residual, worst, transferred) in zip(self.states, self._read(), strict=True):
            st.residual, st.max_abs_residual, st.transferred = residual, worst, transferred

    def _compile(self, dump: Callable[[str, str, dict[str, Any]], None] | None = None,
                 ) -> tuple[Callable[[float], None], Callable[[float], list[float]], Callable[[], list]]:
        """The per-step update of every bond as generated code, with the running sums in closure
        variables: it runs every base step of a run that goes step by step, and a closure
        variable costs a fraction of an attribute or a list slot (0.18 against 0.37 us a bond).

        ``load``/``store`` hand the sums to and from a batched run's ring (:meth:`_evaluate`)."""
        args: dict[str, Any] = {}
        latch, names, update, estimate, read = [], [], [], [], []
        for n, st in enumerate(self.states):
            slots = {}
            for key, (buffer, index) in (("e", st.e_out), ("f", st.f_out), ("hf", st.f_held), ("he", st.e_held)):
                args[f"{key}{n}"] = buffer
                slots[key] = f"{key}{n}[{index}]"
            # the trailing underscore keeps them apart from the buffers' names (hf0, he0, ...)
            state = [f"{v}{n}_" for v in ("pe", "pf", "hf", "he", "res", "worst", "tr")]
            pe, pf, hf, he, res, worst, tr = state
            names += state
            latch += [f"    {pe}, {pf}, {hf}, {he} = {slots['e']}, {slots['f']}, {slots['hf']}, {slots['he']}",
                      f"    {res} = {worst} = {tr} = 0.0"]
            update += [
                f"        e, f = {slots['e']}, {slots['f']}",
                f"        p_out = half * ({pe} + e) * {hf}",
                f"        {res} += p_out - {he} * half * ({pf} + f)",
                f"        if {res} > {worst} or -{res} > {worst}:",
                f"            {worst} = abs({res})",
                f"        {tr} += p_out",
                f"        {pe}, {pf}, {hf}, {he} = e, f, {slots['hf']}, {slots['he']}",
            ]
            estimate.append(f"abs(0.5 * ({pe} + {slots['e']}) * {hf} - {he} * 0.5 * ({pf} + {slots['f']})) * h")
            read.append(f"({res}, {worst}, {tr})")
        nonlocal_line = [f"        nonlocal {', '.join(names)}"] if names else []
        source = "\n".join([
            "def make(" + ", ".join(f"{k}={k}" for k in args) + "):",
            *latch,
            "    def update(dt):",
            *nonlocal_line,
            "        half = 0.5 * dt",
            *(update or ["        pass"]),
            "    def estimate(h):",
            f"        return [{', '.join(estimate)}]",
            "    def read():",
            f"        return [{', '.join(read)}]",
            "    def load():",
            f"        return ({''.join(name + ', ' for name in names)})",
            "    def store(values):",
            *nonlocal_line,
            f"        ({''.join(name + ', ' for name in names)}) = values" if names else "        pass",
            "    return update, estimate, read, load, store",
        ]) + "\n"
        namespace: dict[str, Any] = dict(args)
        filename = register("energy", source)
        exec(compile(source, filename, "exec"), namespace)  # noqa: S102 - our own generated code
        update, estimate, read, self._load, self._store = namespace["make"]()
        forget_with(update, filename)
        if dump is not None:
            dump(filename, source, args)
        return update, estimate, read

    def _interpreted(self) -> tuple[Callable[[float], None], Callable[[float], list[float]], Callable[[], list]]:
        """What :meth:`_compile` generates, as plain Python with the same arithmetic in the same
        order (an execution made with ``codegen=False``): the same sums bit for bit."""
        slots = [(st.e_out, st.f_out, st.f_held, st.e_held) for st in self.states]
        # per bond: previous e_out, f_out, held f, held e, residual, worst |residual|, transferred
        sums = [[e[0][e[1]], f[0][f[1]], hf[0][hf[1]], he[0][he[1]], 0.0, 0.0, 0.0] for e, f, hf, he in slots]

        def update(dt: float) -> None:
            half = 0.5 * dt
            for (e_slot, f_slot, hf_slot, he_slot), bond in zip(slots, sums, strict=True):
                pe, pf, hf, he, res, worst, tr = bond
                e, f = e_slot[0][e_slot[1]], f_slot[0][f_slot[1]]
                p_out = half * (pe + e) * hf
                res += p_out - he * half * (pf + f)
                if res > worst or -res > worst:
                    worst = abs(res)
                tr += p_out
                bond[:] = e, f, hf_slot[0][hf_slot[1]], he_slot[0][he_slot[1]], res, worst, tr

        def estimate(h: float) -> list[float]:
            return [abs(0.5 * (pe + e[0][e[1]]) * hf - he * 0.5 * (pf + f[0][f[1]])) * h
                    for (e, f, _hf, _he), (pe, pf, hf, he, *_rest) in zip(slots, sums, strict=True)]

        def read() -> list[tuple[float, float, float]]:
            return [(res, worst, tr) for *_held, res, worst, tr in sums]

        def load() -> tuple[float, ...]:
            return tuple(value for bond in sums for value in bond)

        def store(values: tuple[float, ...]) -> None:
            for n, bond in enumerate(sums):
                bond[:] = values[7 * n:7 * n + 7]

        self._load, self._store = load, store
        return update, estimate, read

    # base steps sampled before a block is evaluated: numpy costs about 0.2 us a step at this
    # size in a run (0.35 at 1024); the ring of the shipped systems is 0.7 MB
    ring_rows = 4096

    def inline_observe(self, execution: Execution, bind: Callable[[Any, str], str]) -> tuple[list[str], list[str],
                                                                                              list[str]]:
        """The monitor as lines of a batched run's generated code (see
        :meth:`orchestrator.engine.execution.Execution.simulate_until`): (before the run, after each base
        step, after the run).

        Each step copies the bond values as one memoryview slice per buffer into a ring; the
        ring is evaluated with numpy when full and when the batch ends (:meth:`_evaluate`),
        with the same arithmetic in the same order as :meth:`observe`, so the sums are
        identical. Per step that is a few slice copies instead of about 35 Python operations
        a bond."""
        if not self.states:
            return [], [], []
        spans: dict[int, list] = {}  # per block of memory: [block, lowest position, highest position]
        for block, position in self._memory:
            span = spans.setdefault(id(block), [block, position, position])
            span[1], span[2] = min(span[1], position), max(span[2], position)
        columns: dict[int, int] = {}
        width = 0
        copies = []
        for key, (block, low, high) in spans.items():
            columns[key] = width - low
            copies.append((width, high + 1 - low, memoryview(block).cast("B").cast("d"), low))
            width += high + 1 - low
        self._width = width
        # per bond, in the ring row: e_out, f_out, f_held, e_held
        slots = [[columns[id(block)] + position for block, position in self._memory[4 * n:4 * n + 4]]
                 for n in range(len(self.states))]
        # gathered as (e_out, f_out, f_held, e_held) x bond
        self._gather = np.array([[s[0] for s in slots], [s[2] for s in slots], [s[1] for s in slots],
                                 [s[3] for s in slots]]).ravel()
        rows, bonds = self.ring_rows, len(self.states)
        self._ring = np.empty(rows * width)
        self._values = np.empty((4, bonds, rows + 1))
        self._sums = np.empty((bonds, rows + 1))
        self._times = np.empty(rows + 1)
        self._steps = np.arange(rows)
        ring, monitor = bind(memoryview(self._ring), "energy_ring"), bind(self, "energy_monitor")
        evaluate = bind(self._evaluate, f"{monitor}_evaluate")
        # the source runs sliced once: a copy from a ready view costs half of slicing it each time
        fill = f"{monitor}_fill"  # a local of the batch, one per monitor
        step = [f"    # {monitor}: this step's bond values into its ring"]
        step += [f"    {ring}[{fill} + {at}:{fill} + {at + n}] = {bind(view[low:low + n], f'{monitor}_values_{i}')}"
                 for i, (at, n, view, low) in enumerate(copies)]
        step += [f"    {fill} += {width}", f"    if {fill} == {self.ring_rows * width}: {fill} = {evaluate}({fill})"]
        before = [f"    {fill} = 0", f"    {monitor}._ring_step = k + 1"]
        return before, step, [f"    {evaluate}({fill})"]

    def _evaluate(self, filled: int) -> int:
        """Fold the ring's rows (consecutive base steps from ``_ring_step``) into the running
        sums; returns 0, the ring's new fill."""
        rows = filled // self._width
        if rows == 0:
            return 0
        bonds = len(self.states)
        # (e_out / f_out / f_held / e_held, bond, step): step 0 holds the values latched at the
        # previous step, steps 1.. the ring's rows; time runs along the contiguous axis
        values = self._values[:, :, :rows + 1]
        state = np.array(self._load()).reshape(bonds, 7)  # per bond: pe, pf, hf, he, res, worst, tr
        values[:, :, 0] = state[:, :4].T
        values[:, :, 1:] = self._ring[:filled].reshape(rows, self._width)[:, self._gather].T.reshape(4, bonds, rows)
        e, f = values[0, :, 1:], values[1, :, 1:]
        pe, pf, hf, he = (values[q, :, :-1] for q in range(4))
        start, base, scale = self._clock
        times = self._times[:rows + 1]
        times[0] = self._t
        times[1:] = ((self._steps[:rows] + self._ring_step) * base + start) / scale
        half = 0.5 * np.diff(times)
        p_out = half * (pe + e) * hf
        # accumulate adds step after step, as observe does (numpy's sum would add in pairs)
        sums = self._sums[:, :rows + 1]
        sums[:, 0] = state[:, 4]
        np.subtract(p_out, he * half * (pf + f), out=sums[:, 1:])
        np.add.accumulate(sums, axis=1, out=sums)
        residual = sums[:, rows].copy()
        worst = np.maximum(state[:, 5], np.abs(sums[:, 1:]).max(axis=1))
        sums[:, 0] = state[:, 6]
        sums[:, 1:] = p_out
        transferred = np.add.accumulate(sums, axis=1, out=sums)[:, rows]
        state = np.column_stack((values[:, :, rows].T, residual, worst, transferred))
        self._store(tuple(state.ravel().tolist()))
        self._t = float(times[rows])
        self._ring_step += rows
        return 0

    def finish(self, execution: Execution) -> None:
        pass

    def summary(self) -> dict[str, Any]:
        if self.states:
            self.sync()
        bonds = {st.bond.name: {"effort": f"{st.bond.effort_side}.{st.bond.effort_output}",
                                "flow": f"{st.bond.flow_side}.{st.bond.flow_output}",
                                "energy_residual_J": st.residual, "max_abs_energy_residual_J": st.max_abs_residual,
                                "energy_transferred_J": st.transferred} for st in self.states}
        worst = max((st.max_abs_residual for st in self.states), default=None)
        return {"power_bonds": bonds, "worst_bond_energy_residual_J": worst}
