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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from orchestrator.system import ResolvedBond

if TYPE_CHECKING:
    from orchestrator.master import Execution


_FIELDS = ("prev_e", "prev_f", "held_f", "held_e", "residual", "max_abs_residual", "transferred")


@dataclass(slots=True)
class BondState:
    """One bond's slots in the buffers and its running sums.

    The sums live in one list (``values``, in ``_FIELDS`` order): the per-step update unpacks
    and stores it whole, a fraction of the cost of an attribute access per field.
    """

    bond: ResolvedBond
    e_out: tuple[Any, int]
    f_held: tuple[Any, int]
    f_out: tuple[Any, int]
    e_held: tuple[Any, int]
    values: list[float] = field(default_factory=lambda: [0.0] * len(_FIELDS))


def _field(index: int) -> property:
    def get(self: BondState) -> float:
        return self.values[index]

    def put(self: BondState, value: float) -> None:
        self.values[index] = value

    return property(get, put)


for _index, _name in enumerate(_FIELDS):
    setattr(BondState, _name, _field(_index))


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
        self._update = self._compile()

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
        self._update(dt)

    def _compile(self) -> Callable[[float], None]:
        """The per-step update of every bond as generated straight-line code: it runs every base
        step of every run, and constant buffer indices save the tuple unpacking of a loop."""
        args: dict[str, Any] = {}
        lines = []
        for n, st in enumerate(self.states):
            for key, (buffer, _index) in (("e", st.e_out), ("f", st.f_out), ("hf", st.f_held), ("he", st.e_held)):
                args[f"{key}{n}"] = buffer
            args[f"s{n}"] = st.values
            lines += [
                f"    prev_e, prev_f, held_f, held_e, residual, worst, transferred = s{n}",
                f"    e, f = e{n}[{st.e_out[1]}], f{n}[{st.f_out[1]}]",
                "    p_out = 0.5 * (prev_e + e) * held_f",
                "    residual += dt * (p_out - held_e * 0.5 * (prev_f + f))",
                "    if residual > worst or -residual > worst:",
                "        worst = abs(residual)",
                f"    s{n}[:] = (e, f, hf{n}[{st.f_held[1]}], he{n}[{st.e_held[1]}], residual, worst, "
                "transferred + dt * p_out)",
            ]
        source = "def update(dt, " + ", ".join(f"{k}={k}" for k in args) + "):\n" + ("\n".join(lines) or "    pass")
        namespace: dict[str, Any] = dict(args)
        exec(compile(source + "\n", "<cranesim energy>", "exec"), namespace)  # noqa: S102 - our own generated code
        return namespace["update"]

    def finish(self, execution: Execution) -> None:
        pass

    def summary(self) -> dict[str, Any]:
        bonds = {st.bond.name: {"effort": f"{st.bond.effort_side}.{st.bond.effort_output}",
                                "flow": f"{st.bond.flow_side}.{st.bond.flow_output}",
                                "energy_residual_J": st.residual, "max_abs_energy_residual_J": st.max_abs_residual,
                                "energy_transferred_J": st.transferred} for st in self.states}
        worst = max((st.max_abs_residual for st in self.states), default=None)
        return {"power_bonds": bonds, "worst_bond_energy_residual_J": worst}
