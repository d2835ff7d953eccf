"""Operability: the share of a sweep's cases meeting every criterion, per cell of x by y.

A cell pools every case with its x and y values (and its compare value): seeds, and any axis
the table does not show. Only cases that completed, with every KPI the criteria name, are
judged; a cell says how many it has, how many were judged and how many met the criteria, so a
cell whose runs failed is never shown as 'not operable' (nor as 'operable').
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.sweeps.spec import Criterion, OperabilitySpec


def criteria_met(criteria: list[Criterion], status: str | None, kpis: dict[str, Any]) -> bool | None:
    """True/False when a completed case has every KPI the criteria need; None when it can't be judged."""
    if status != "completed":
        return None
    values: dict[str, float] = {}
    for c in criteria:
        for name in c.expression.names:
            v = kpis.get(name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                return None
            values[name] = float(v)
    return all(bool(c.expression(values)) for c in criteria)


def missing_kpis(criteria: list[Criterion], rows: list[dict[str, Any]]) -> dict[str, int]:
    """KPI name -> how many completed cases lack it (the system has no signal for it, usually)."""
    out: dict[str, int] = {}
    names = dict.fromkeys(n for c in criteria for n in c.expression.names)
    for row in rows:
        if row.get("status") != "completed":
            continue
        for n in names:
            v = row.get(n)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                out[n] = out.get(n, 0) + 1
    return out


@dataclass
class Cell:
    cases: int = 0
    evaluated: int = 0
    operable: int = 0

    @property
    def fraction(self) -> float:
        return self.operable / self.evaluated if self.evaluated else math.nan

    @property
    def complete(self) -> bool:
        return self.evaluated == self.cases


@dataclass
class OperabilityTable:
    spec: OperabilitySpec
    criteria: list[str]
    compare_values: list[Any]
    x_values: list[Any]
    y_values: list[Any]
    cells: dict[tuple[Any, Any, Any], Cell] = field(default_factory=dict)

    def cell(self, x: Any, y: Any, compare: Any = None) -> Cell:
        return self.cells.get((compare, x, y), Cell())

    def panel_title(self, compare: Any) -> str:
        if self.spec.compare is None:
            return "all cases"
        label = self.spec.labels.get(compare)
        return f"{self.spec.compare} = {compare}" + (f" ({label})" if label else "")

    def write_csv(self, path: Path) -> Path:
        """Long form: one row per cell, with the counts behind each fraction."""
        header = ([self.spec.compare] if self.spec.compare else []) + [self.spec.x, self.spec.y, "cases",
                                                                       "evaluated", "operable", "fraction"]
        tmp = path.with_suffix(".csv.partial")
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(header)
            for c in self.compare_values:
                for y in self.y_values:
                    for x in self.x_values:
                        cell = self.cell(x, y, c)
                        w.writerow(([c] if self.spec.compare else []) + [x, y, cell.cases, cell.evaluated,
                                                                         cell.operable,
                                                                         "" if math.isnan(cell.fraction)
                                                                         else repr(cell.fraction)])
        tmp.replace(path)
        return path

    def to_text(self) -> str:
        """The table as engineers read it: y (Hs) downwards from the largest, x (Tp) across."""
        lines = ["operability: fraction of cases meeting " + " and ".join(self.criteria)]
        corner = f"{self.spec.y} \\ {self.spec.x}"
        width = max(7, *(len(_text(x)) + 1 for x in self.x_values))
        first = max(len(corner), *(len(_text(y)) for y in self.y_values))
        for c in self.compare_values:
            lines.append(self.panel_title(c))
            lines.append(corner.rjust(first) + "".join(_text(x).rjust(width) for x in self.x_values))
            for y in reversed(self.y_values):
                cells = []
                for x in self.x_values:
                    cell = self.cell(x, y, c)
                    text = "-" if math.isnan(cell.fraction) else f"{cell.fraction:.2f}"
                    cells.append((text + ("*" if cell.cases and not cell.complete else "")).rjust(width))
                lines.append(_text(y).rjust(first) + "".join(cells))
        if any(not cell.complete for cell in self.cells.values()):
            lines.append("* some cases of the cell did not complete or lack a KPI: the fraction is over the "
                         "others; - none could be judged")
        return "\n".join(lines)

    def heatmap(self, path: Path, title: str = "", labels: dict[str, str] | None = None) -> Path:
        """One panel per compare value (e.g. without and with heave compensation), side by side.

        ``labels`` names the axes (``{"ship.sea.Hs": "ship.sea.Hs [m]"}``, see :func:`axis_labels`);
        a parameter without one is labelled by its name."""
        labels = labels or {}
        import numpy as np
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.colors import ListedColormap
        from matplotlib.figure import Figure

        # Figure + Agg canvas, not pyplot: no global backend state in a process that may be the
        # user's own (the Python API) or a worker.
        n = len(self.compare_values)
        nx, ny = len(self.x_values), len(self.y_values)
        fig = Figure(figsize=(1.5 + n * max(3.5, 0.55 * nx + 1.2), max(3.2, 0.45 * ny + 1.6)), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
        import matplotlib

        cmap = ListedColormap(matplotlib.colormaps["RdYlGn"](np.linspace(0, 1, 256))).with_extremes(bad="#d0d0d0")
        image = None
        for ax, c in zip(axes, self.compare_values, strict=True):
            grid = np.full((ny, nx), np.nan)
            for j, y in enumerate(self.y_values):
                for i, x in enumerate(self.x_values):
                    grid[j, i] = self.cell(x, y, c).fraction
            image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", cmap=cmap, vmin=0.0, vmax=1.0,
                              aspect="auto", interpolation="nearest")
            for j, y in enumerate(self.y_values):
                for i, x in enumerate(self.x_values):
                    cell = self.cell(x, y, c)
                    text = "n/a" if math.isnan(cell.fraction) else f"{100 * cell.fraction:.0f}%"
                    if cell.cases and not cell.complete:
                        text += "*"
                    ax.text(i, j, text, ha="center", va="center", fontsize=8,
                            color="black" if math.isnan(cell.fraction) or 0.25 < cell.fraction < 0.8 else "white")
            ax.set_xticks(range(nx), [_text(x) for x in self.x_values], rotation=45 if nx > 8 else 0)
            ax.set_yticks(range(ny), [_text(y) for y in self.y_values])
            ax.set_xlabel(labels.get(self.spec.x, self.spec.x))
            ax.set_title(self.panel_title(c), fontsize=10)
        axes[0].set_ylabel(labels.get(self.spec.y, self.spec.y))
        if image is not None:
            fig.colorbar(image, ax=list(axes), label="fraction of cases meeting the criteria", shrink=0.9)
        heading = (title + ": " if title else "") + " and ".join(self.criteria)
        if any(not cell.complete for cell in self.cells.values()):
            heading += "\n* some cases did not complete or lack a KPI (fraction over the others)"
        fig.suptitle(heading, fontsize=10)
        fig.savefig(path, dpi=110)
        return path


def axis_labels(system: Any, names: list[str]) -> dict[str, str]:
    """``instance.variable [unit]`` for each swept parameter, the unit from the model description
    (a parameter without a unit keeps its bare name)."""
    out = {}
    for name in names:
        instance, _, variable = name.partition(".")
        unit = system.units.get(instance)
        info = unit.variables.get(variable) if unit is not None else None
        out[name] = f"{name} [{info.unit}]" if info is not None and info.unit and info.unit != "1" else name
    return out


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _ordered(values: list[Any]) -> list[Any]:
    unique = list(dict.fromkeys(values))
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in unique):
        return sorted(unique)
    return unique


def operability_table(rows: list[dict[str, Any]], criteria: list[Criterion], spec: OperabilitySpec) -> OperabilityTable:
    """Group ``rows`` (a case each: parameter values, KPIs, status) into the table's cells."""
    table = OperabilityTable(spec, [c.source for c in criteria],
                             _ordered([r.get(spec.compare) for r in rows]) if spec.compare else [None],
                             _ordered([r[spec.x] for r in rows]), _ordered([r[spec.y] for r in rows]))
    for row in rows:
        key = (row.get(spec.compare) if spec.compare else None, row[spec.x], row[spec.y])
        cell = table.cells.setdefault(key, Cell())
        cell.cases += 1
        met = criteria_met(criteria, row.get("status"), row)
        if met is not None:
            cell.evaluated += 1
            cell.operable += met
    return table


def read_sweep_csv(path: Path) -> list[dict[str, Any]]:
    """Rows of a ``sweep.csv`` with numbers, booleans and empty cells turned back into values."""
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _parse(text: str | None) -> Any:
    if text is None or text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text
