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

from orchestrator.system import ResolvedBond

if TYPE_CHECKING:
    from orchestrator.master import Execution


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
        return buf.values, index

    def start(self, execution: Execution) -> None:
        self.states = []
        for b in self.bonds:
            st = BondState(b, self._slot(execution, b.effort_side, b.effort_output, True),
                           self._slot(execution, b.effort_side, b.flow_input, False),
                           self._slot(execution, b.flow_side, b.flow_output, True),
                           self._slot(execution, b.flow_side, b.effort_input, False))
            self.states.append(st)
        self._t = execution.time
        self._update, self._estimate, self._read = self._compile()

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

    def _compile(self) -> tuple[Callable[[float], None], Callable[[float], list[float]], Callable[[], list]]:
        """The per-step update of every bond as generated code, with the running sums in closure
        variables: it runs every base step of every run, and a closure variable costs a
        fraction of an attribute or a list slot (0.18 against 0.37 us a bond here)."""
        args: dict[str, Any] = {}
        latch, names, update, estimate, read = [], [], [], [], []
        for n, st in enumerate(self.states):
            slots = {}
            for key, (buffer, index) in (("e", st.e_out), ("f", st.f_out), ("hf", st.f_held), ("he", st.e_held)):
                args[f"{key}{n}"] = buffer
                slots[key] = f"{key}{n}[{index}]"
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
            "    return update, estimate, read",
        ]) + "\n"
        namespace: dict[str, Any] = dict(args)
        exec(compile(source, "<cranesim energy>", "exec"), namespace)  # noqa: S102 - our own generated code
        return namespace["make"]()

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
