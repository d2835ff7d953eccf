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

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from orchestrator.system import ResolvedBond

if TYPE_CHECKING:
    from orchestrator.master import Execution


@dataclass(slots=True)
class BondState:
    bond: ResolvedBond
    e_out: tuple[Any, int]
    f_held: tuple[Any, int]
    f_out: tuple[Any, int]
    e_held: tuple[Any, int]
    prev_e: float = 0.0
    prev_f: float = 0.0
    held_f: float = 0.0
    held_e: float = 0.0
    residual: float = 0.0
    max_abs_residual: float = 0.0
    transferred: float = 0.0
    last_step_residual: float = 0.0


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
        self._latch()

    def _latch(self) -> None:
        for st in self.states:
            st.prev_e = st.e_out[0][st.e_out[1]]
            st.prev_f = st.f_out[0][st.f_out[1]]
            st.held_f = st.f_held[0][st.f_held[1]]
            st.held_e = st.e_held[0][st.e_held[1]]

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        dt = time - self._t
        if dt <= 0:
            return
        self._t = time
        # Runs every base step of every run: locals and one pass (latching included) keep it
        # near 0.2 us a bond.
        for st in self.states:
            (eb, ei), (fb, fi) = st.e_out, st.f_out
            e_now, f_now = eb[ei], fb[fi]
            p_out = 0.5 * (st.prev_e + e_now) * st.held_f
            step_residual = dt * (p_out - st.held_e * 0.5 * (st.prev_f + f_now))
            st.last_step_residual = step_residual
            residual = st.residual + step_residual
            st.residual = residual
            st.transferred += dt * p_out
            if residual > st.max_abs_residual or -residual > st.max_abs_residual:
                st.max_abs_residual = abs(residual)
            st.prev_e, st.prev_f = e_now, f_now
            hb, hi = st.f_held
            st.held_f = hb[hi]
            hb, hi = st.e_held
            st.held_e = hb[hi]

    def finish(self, execution: Execution) -> None:
        pass

    def summary(self) -> dict[str, Any]:
        bonds = {st.bond.name: {"effort": f"{st.bond.effort_side}.{st.bond.effort_output}",
                                "flow": f"{st.bond.flow_side}.{st.bond.flow_output}",
                                "energy_residual_J": st.residual, "max_abs_energy_residual_J": st.max_abs_residual,
                                "energy_transferred_J": st.transferred} for st in self.states}
        worst = max((st.max_abs_residual for st in self.states), default=None)
        return {"power_bonds": bonds, "worst_bond_energy_residual_J": worst}
