"""Standalone native FMUs of the hydraulic units: FMI 2.0 co-simulation in plain C, no Python.

``cranesim export --native`` writes ``CraneHydraulics.fmu`` and ``WinchHydraulics.fmu``
(docs/architecture.md, "Native FMUs"). Each carries:

* ``binaries/linux64/<id>.so``, compiled at export time by the system compiler with the
  kernels' flags (warnings are errors) and hidden symbols but the FMI functions;
* ``sources/``: the unit's whole program (the generated bond-graph kernel, its index tables
  and the unit logic of ``units/hydraulics/csrc``, :mod:`units.hydraulics.native_unit`),
  the generated FMI 2.0 interface and ``buildDescription.xml``, so another tool compiles it
  for its platform (the FMI 2.0 headers are the standard's, from that tool or from fmpy);
* ``modelDescription.xml`` written by the PythonFMU unit's own :meth:`to_xml` from the same
  declaration tables, with the co-simulation capabilities of the C code: the same
  variables, value references, units, causalities, start values and power-bond ports.

The circuit's constants are compiled in at their export values (the defaults): the bond
graph's laws carry them as literals. The parameters that only set the start or the unit's
logic at run time (:data:`RUNTIME`) are read when initialization ends, as the PythonFMU unit
reads them; setting any other parameter to a value other than its export value is refused
with fmi2Error naming it. A unit whose graph holds a law without a C form is refused at
export with exit 2 naming the law; IdealActuators has no bond graph (its PID loops are
plain Python), so the generator does not apply to it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, SubElement, tostring

from orchestrator.errors import BuildError, InputError

NATIVE_UNITS = ("CraneHydraulics", "WinchHydraulics")
NATIVE_CFLAGS = ("-fvisibility=hidden",)
"""On top of the kernels' flags: only the FMI functions leave the library."""


@dataclass(frozen=True)
class RuntimeParameter:
    """A P slot the native FMU sets from its variables when initialization ends.

    ``expression`` is C over ``V(name)``, the value of the variable ``name``.
    """

    slot: str
    expression: str


def _holding(prefix: str, effort: str) -> str:
    # units.hydraulics.start_efforts.start_effort: the crane's holding effort, or the *0 parameter
    return f"(V(holding.from_crane) != 0.0 ? V({prefix}.{effort}_hold) : V({prefix}.{effort}0))"


RUNTIME: dict[str, tuple[RuntimeParameter, ...]] = {
    "CraneHydraulics": (
        RuntimeParameter("RTOL", "V(solver.rtol)"),
        RuntimeParameter("CAVITATION", "V(cavitation.pressure)"),
        RuntimeParameter("BOOM_F0", _holding("boom_cyl", "force")),
        RuntimeParameter("JIB_F0", _holding("jib_cyl", "force")),
        RuntimeParameter("SLEW_T0", _holding("slew", "torque")),
    ),
    "WinchHydraulics": (
        RuntimeParameter("RTOL", "V(solver.rtol)"),
        RuntimeParameter("CAVITATION", "V(cavitation.pressure)"),
        RuntimeParameter("WIRE_LENGTH0", "V(wire.length0)"),
        RuntimeParameter("WIRE_LENGTH_MIN", "V(wire.length_min)"),
        RuntimeParameter("WIRE_LENGTH_MAX", "V(wire.length_max)"),
    ),
}
"""Per unit, the run-time parameters and how the P slot follows from the variables."""
IGNORED = {"solver.restart"}
"""Parameters of the Python kernel only: any value is accepted and changes nothing in C."""
INIT_OUTPUTS = {"WinchHydraulics": ("wire.length", "wire.length0")}
"""An output that follows a parameter during initialization (as the PythonFMU unit's does)."""


def fmi_headers() -> Path:
    """The FMI 2.0 headers fmpy ships (``fmpy/c-code``), used at build time, not copied into the FMU."""
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise BuildError(f"the FMI 2.0 headers are not in {folder} (fmpy installed without its c-code?)")
    return folder


def _slave(unit: str) -> Any:
    from units.hydraulics.cranesim_crane_hydraulics import CraneHydraulics
    from units.hydraulics.cranesim_winch_hydraulics import WinchHydraulics

    classes = {"CraneHydraulics": CraneHydraulics, "WinchHydraulics": WinchHydraulics}
    if unit not in classes:
        why = ("its PID loops are plain Python, not a bond graph the C generator translates"
               if unit == "IdealActuators" else "it is not a bond-graph unit")
        raise InputError(f"{unit} has no native FMU: {why}", place="command line",
                         expected="one of " + ", ".join(NATIVE_UNITS))
    return classes[unit](instance_name=unit)


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("%", " percent") + '"'


def _c_double(v: float) -> str:
    from units.bondgraph.symbolic import _c_literal

    return _c_literal(float(v))


@dataclass
class NativeUnitSpec:
    """Everything the generated FMI layer of one unit needs, taken from its PythonFMU slave."""

    unit: str
    slave: Any
    model: Any
    program: Any
    description: Element


def unit_spec(unit: str) -> NativeUnitSpec:
    """The slave at its defaults, its model and C program, and the model description to ship."""
    from units.bondgraph.ccode import NoCFormError

    slave = _slave(unit)
    params = slave._parameters()
    model = slave.model_class(params)
    try:
        program = model.c_program()
    except NoCFormError as exc:
        raise InputError(f"{unit} cannot be exported as a native FMU: {exc}", place=f"{unit} bond graph",
                         expected="every law with a C form (a template, units.bondgraph.laws)") from None
    return NativeUnitSpec(unit, slave, model, program, _model_description(slave, unit))


def _model_description(slave: Any, unit: str) -> Element:
    root = slave.to_xml()
    root.set("generationTool", "cranesim native export (generated C, no Python)")
    cs = root.find("CoSimulation")
    for child in list(cs):
        cs.remove(child)
    cs.attrib.clear()
    cs.attrib.update({"modelIdentifier": unit, "needsExecutionTool": "false",
                      "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
                      "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
                      "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
                      "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
                      "providesDirectionalDerivative": "false"})
    files = SubElement(cs, "SourceFiles")
    for name in _source_names(unit):
        SubElement(files, "File", name=name)
    return root


def _source_names(unit: str) -> tuple[str, str]:
    return f"{unit}_unit.c", f"{unit}_fmi2.c"


def _variables(slave: Any) -> list[tuple[int, Any, Any]]:
    """(value reference, PythonFMU variable, cranesim spec) by value reference."""
    specs = slave.specs()
    out = []
    for vr, var in sorted(slave.vars.items()):
        out.append((vr, var, specs[var.name]))
    return out


def fmi_source(spec: NativeUnitSpec) -> str:
    """The generated FMI 2.0 co-simulation interface of one unit (a second translation unit)."""
    slave, model, unit = spec.slave, spec.model, spec.unit
    layout = spec.program.layout
    pslots, pvalues = layout.constant_slots(model.params, model.compiled)
    sslots, ns = layout.state_slots(model.compiled)
    variables = _variables(slave)
    nv = max(vr for vr, _, _ in variables) + 1
    by_name = {s.name: vr for vr, _, s in variables}
    by_attr = {s.attribute: vr for vr, _, s in variables}
    types, causes, starts, names, runtime = ["R"] * nv, ["l"] * nv, ["0.0"] * nv, ['""'] * nv, ["0"] * nv
    strings: list[tuple[int, str]] = []
    for vr, _var, s in variables:
        value = getattr(slave, s.attribute)
        types[vr] = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}[s.type_name]
        causes[vr] = {"input": "i", "output": "o", "parameter": "p"}.get(s.causality, "l")
        names[vr] = _c_string(s.name)
        if s.type_name == "String":
            strings.append((vr, str(value)))
        else:
            starts[vr] = _c_double(float(value))
    runtime_names = {n for rp in RUNTIME[unit] for n in _names_in(rp.expression)} | IGNORED
    for n in runtime_names:
        runtime[by_name[n]] = "1"

    def v(expression: str) -> str:
        for n in sorted(_names_in(expression), key=len, reverse=True):
            expression = expression.replace(f"V({n})", f"inst->s.V[{by_name[n]}]")
        return expression

    in_vr = [by_attr[a] for a in layout.inputs]
    out_vr = [by_attr[a] for a in layout.outputs]
    o_min = layout.outputs.index("pressure_min")
    o_cav = layout.outputs.index("cavitation")
    apply_runtime = "\n".join(f"    inst->s.P[{pslots[rp.slot]}] = {v(rp.expression)};" for rp in RUNTIME[unit])
    init_out = ""
    if unit in INIT_OUTPUTS:
        out_name, par = INIT_OUTPUTS[unit]
        init_out = f"    inst->s.V[{by_name[out_name]}] = inst->s.V[{by_name[par]}];"
    str_vrs = ", ".join(str(vr) for vr, _ in strings) or "-1"
    str_starts = ", ".join(_c_string(t) for _, t in strings) or '""'
    fields = dict(
        UNIT=unit, GUID=spec.description.get("guid"), NS=ns, NP=len(pvalues), NIN=len(layout.inputs),
        NOUT=len(layout.outputs), NV=nv, NSTR=max(len(strings), 1), NSTR_USED=len(strings),
        S_OUT=sslots["OUT"], O_MIN=o_min, O_CAV=o_cav,
        VTYPE="".join(types), VCAUS="".join(causes), VSTART=", ".join(starts), VNAME=", ".join(names),
        RUNTIME=", ".join(runtime), P0=", ".join(_c_double(x) for x in pvalues),
        IN_VR=", ".join(map(str, in_vr)), OUT_VR=", ".join(map(str, out_vr)), STR_VR=str_vrs,
        STR_START=str_starts, APPLY_RUNTIME=apply_runtime, INIT_OUTPUTS=init_out,
        CAV_THRESHOLD=f"inst->s.P[{pslots['CAVITATION']}]")
    text = FMI2_C
    for key, value in fields.items():
        text = text.replace("@" + key + "@", str(value))
    return text


def _names_in(expression: str) -> set[str]:
    import re

    return set(re.findall(r"V\(([^)]+)\)", expression))


def build_description(unit: str) -> bytes:
    root = Element("fmiBuildDescription", fmiVersion="3.0")
    config = SubElement(root, "BuildConfiguration", modelIdentifier=unit)
    files = SubElement(config, "SourceFileSet", language="C99")
    for name in _source_names(unit):
        SubElement(files, "SourceFile", name=name)
    SubElement(config, "Library", name="m")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root)


def compile_fmu_binary(sources: list[Path], dest: Path) -> Path:
    """Compile the FMU's sources into its shared library with the kernels' flags."""
    from units.bondgraph.native import CFLAGS, find_compiler

    cc = find_compiler()
    if cc is None:
        raise BuildError("no C compiler (cc/gcc, or $CC) found: a native FMU is compiled at export")
    dest.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc, *CFLAGS, *NATIVE_CFLAGS, "-I", str(fmi_headers()), "-o", str(dest), *map(str, sources), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{cc} rejected the native FMU's C ({dest.stem}):\n{proc.stderr.strip()[-4000:]}")
    return dest


def export_native_fmu(unit: str, out: Path) -> Path:
    """Write ``out/<unit>.fmu``: sources, binary and model description (module docstring)."""
    spec = unit_spec(unit)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cranesim_native_") as tmp:
        root = Path(tmp)
        src = root / "sources"
        src.mkdir()
        unit_c, fmi_c = _source_names(unit)
        (src / unit_c).write_text(spec.program.c_text(), encoding="utf-8")
        (src / fmi_c).write_text(fmi_source(spec), encoding="utf-8")
        (src / "buildDescription.xml").write_bytes(build_description(unit))
        compile_fmu_binary([src / unit_c, src / fmi_c], root / "binaries" / "linux64" / f"{unit}.so")
        (root / "modelDescription.xml").write_bytes(b'<?xml version="1.0" encoding="UTF-8"?>\n'
                                                     + tostring(spec.description))
        dest = out / f"{unit}.fmu"
        partial = dest.with_suffix(f".{os.getpid()}.partial")
        with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for file in sorted(root.rglob("*")):
                if file.is_file():
                    zf.write(file, file.relative_to(root).as_posix())
        os.replace(partial, dest)
    return dest


def export_native(out: Path, units: tuple[str, ...] = NATIVE_UNITS) -> dict[str, Any]:
    """The native FMUs, and the hydraulic system's ``.ssp`` with them in place of the PythonFMU ones."""
    from orchestrator.crane.export import SYSTEMS_DIR, export_system, unit_fmu_files

    out = Path(out)
    fmus = {unit: export_native_fmu(unit, out) for unit in units}
    with tempfile.TemporaryDirectory(prefix="cranesim_native_ssp_") as tmp:
        members = unit_fmu_files(Path(tmp), overrides=fmus)
        system = export_system(SYSTEMS_DIR / "hydraulic" / "SystemStructure.ssd", Path(tmp), members)
        ssp = out / "hydraulic_native.ssp"
        shutil.copy2(system["ssp"], ssp)
    return {"fmus": fmus, "ssp": ssp}


FMI2_C = r"""/* Generated by orchestrator.crane.native_export: the FMI 2.0 co-simulation interface of @UNIT@.
 * The unit's step is cu_step of @UNIT@_unit.c; this file keeps the variables by value
 * reference, the FMI state machine, the FMU state and the log (docs/architecture.md). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#define NS @NS@
#define NP @NP@
#define NIN @NIN@
#define NOUT @NOUT@
#define NV @NV@
#define NSTR @NSTR@
#define NSTR_USED @NSTR_USED@
#define S_OUT @S_OUT@
#define STR_LEN 64
#define STATE_MAGIC 0x43534e31 /* "CSN1" */

int cu_dims(int *d);
int cu_start(double *S, const double *P, const double *in);
int cu_step(double *S, const double *P, const double *in, double dt, long *stats);

static const char *GUID = "@GUID@";
/* per value reference: type (R real, I integer, B boolean, S string), causality (i input,
 * o output, p parameter, l other), start value, name, read at run time (1) or fixed (0) */
static const char VTYPE[NV + 1] = "@VTYPE@";
static const char VCAUS[NV + 1] = "@VCAUS@";
static const double VSTART[NV] = {@VSTART@};
static const char *VNAME[NV] = {@VNAME@};
static const int RUNTIME[NV] = {@RUNTIME@};
static const double P0[NP] = {@P0@};
static const int IN_VR[NIN] = {@IN_VR@};
static const int OUT_VR[NOUT] = {@OUT_VR@};
static const int STR_VR[NSTR] = {@STR_VR@};
static const char *STR_START[NSTR] = {@STR_START@};

enum { INSTANTIATED, INITIALIZING, STEPPING, TERMINATED };

typedef struct {
    int magic, phase, cavitating, pad;
    double time;
    double V[NV];
    char str[NSTR][STR_LEN];
    double S[NS];
    double P[NP];
} Snapshot;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    Snapshot s;
    double in[NIN];
    long stats[4];
} Instance;

static void say(Instance *inst, fmi2Status status, const char *category, const char *fmt, ...)
{
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    for (char *c = msg; *c; c++)
        if (*c == '%') *c = ' '; /* the logger reads the message as a format */
    if (inst->cb.logger && (inst->logging || status != fmi2OK))
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, msg);
}

static void defaults(Instance *inst)
{
    memset(&inst->s, 0, sizeof inst->s);
    inst->s.magic = STATE_MAGIC;
    inst->s.phase = INSTANTIATED;
    memcpy(inst->s.V, VSTART, sizeof VSTART);
    for (int k = 0; k < NSTR_USED; k++) {
        strncpy(inst->s.str[k], STR_START[k], STR_LEN - 1);
    }
    memcpy(inst->s.P, P0, sizeof P0);
}

static int string_slot(fmi2ValueReference vr)
{
    for (int k = 0; k < NSTR_USED; k++)
        if ((fmi2ValueReference)STR_VR[k] == vr) return k;
    return -1;
}

static void publish(Instance *inst)
{
    for (int k = 0; k < NOUT; k++) inst->s.V[OUT_VR[k]] = inst->s.S[S_OUT + k];
}

/* ------------------------------------------------------------------ common functions */
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[])
{
    (void)n; (void)cats;
    ((Instance *)c)->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                          const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)resources; (void)visible;
    int d[6];
    cu_dims(d);
    if (d[0] != NS || d[1] != NP || d[2] != NIN || d[3] != NOUT) return NULL;
    Instance *inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    if (cb) inst->cb = *cb;
    strncpy(inst->name, name ? name : "@UNIT@", sizeof inst->name - 1);
    inst->logging = loggingOn ? 1 : 0;
    if (type != fmi2CoSimulation) {
        say(inst, fmi2Error, "logStatusError", "@UNIT@ is a co-simulation FMU only");
        free(inst);
        return NULL;
    }
    if (guid && strcmp(guid, GUID) != 0) {
        say(inst, fmi2Error, "logStatusError", "GUID %s does not match this FMU's %s", guid, GUID);
        free(inst);
        return NULL;
    }
    defaults(inst);
    return inst;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) { free(c); }

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                           fmi2Boolean stopDefined, fmi2Real stop)
{
    Instance *inst = (Instance *)c;
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    if (inst->s.phase != INSTANTIATED) {
        say(inst, fmi2Error, "logStatusError", "fmi2SetupExperiment is allowed after fmi2Instantiate only");
        return fmi2Error;
    }
    inst->s.time = start;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (inst->s.phase != INSTANTIATED) {
        say(inst, fmi2Error, "logStatusError", "fmi2EnterInitializationMode is allowed after fmi2Instantiate only");
        return fmi2Error;
    }
    inst->s.phase = INITIALIZING;
@INIT_OUTPUTS@
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (inst->s.phase != INITIALIZING) {
        say(inst, fmi2Error, "logStatusError", "fmi2ExitInitializationMode is allowed in initialization mode only");
        return fmi2Error;
    }
    memcpy(inst->s.P, P0, sizeof P0);
@APPLY_RUNTIME@
    for (int k = 0; k < NIN; k++) inst->in[k] = inst->s.V[IN_VR[k]];
    cu_start(inst->s.S, inst->s.P, inst->in);
    publish(inst);
    inst->s.cavitating = 0;
    inst->s.phase = STEPPING;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c)
{
    ((Instance *)c)->s.phase = TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c)
{
    defaults((Instance *)c);
    return fmi2OK;
}

/* ------------------------------------------------------------------ values */
static fmi2Status check_vr(Instance *inst, fmi2ValueReference vr, char type, const char *what)
{
    if (vr >= NV || VTYPE[vr] != type) {
        say(inst, fmi2Error, "logStatusError", "%s: value reference %u is not a variable of this type",
            what, (unsigned)vr);
        return fmi2Error;
    }
    return fmi2OK;
}

static fmi2Status check_set(Instance *inst, fmi2ValueReference vr, double value, const char *what)
{
    if (check_vr(inst, vr, VTYPE[vr < NV ? vr : 0], what) != fmi2OK) return fmi2Error;
    if (VCAUS[vr] == 'o') {
        say(inst, fmi2Error, "logStatusError", "%s: %s is an output and cannot be set", what, VNAME[vr]);
        return fmi2Error;
    }
    if (VCAUS[vr] == 'p') {
        if (inst->s.phase == STEPPING || inst->s.phase == TERMINATED) {
            say(inst, fmi2Error, "logStatusError", "%s: parameter %s is fixed once initialization ends", what,
                VNAME[vr]);
            return fmi2Error;
        }
        /* the description writes starts to 16 digits: its own value is this one */
        if (!RUNTIME[vr] && !(fabs(value - VSTART[vr]) <= 1e-15 * fabs(VSTART[vr]))) {
            say(inst, fmi2Error, "logStatusError",
                "%s: parameter %s is compiled into this native FMU at %.17g (its export value); another value "
                "needs the PythonFMU @UNIT@.fmu", what, VNAME[vr], VSTART[vr]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        if (check_vr(inst, vr[k], 'R', "fmi2GetReal") != fmi2OK) return fmi2Error;
        value[k] = inst->s.V[vr[k]];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        if (check_vr(inst, vr[k], 'I', "fmi2GetInteger") != fmi2OK) return fmi2Error;
        value[k] = (fmi2Integer)inst->s.V[vr[k]];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])
{
    Instance *inst = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        if (check_vr(inst, vr[k], 'B', "fmi2GetBoolean") != fmi2OK) return fmi2Error;
        value[k] = inst->s.V[vr[k]] != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[])
{
    Instance *inst = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        int slot = string_slot(vr[k]);
        if (check_vr(inst, vr[k], 'S', "fmi2GetString") != fmi2OK || slot < 0) return fmi2Error;
        value[k] = inst->s.str[slot];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        if (check_vr(inst, vr[k], 'R', "fmi2SetReal") != fmi2OK) return fmi2Error;
        if (check_set(inst, vr[k], value[k], "fmi2SetReal") != fmi2OK) return fmi2Error;
        inst->s.V[vr[k]] = value[k];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        if (check_vr(inst, vr[k], 'I', "fmi2SetInteger") != fmi2OK) return fmi2Error;
        if (check_set(inst, vr[k], (double)value[k], "fmi2SetInteger") != fmi2OK) return fmi2Error;
        inst->s.V[vr[k]] = (double)value[k];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Boolean value[])
{
    Instance *inst = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        double v = value[k] ? 1.0 : 0.0;
        if (check_vr(inst, vr[k], 'B', "fmi2SetBoolean") != fmi2OK) return fmi2Error;
        if (check_set(inst, vr[k], v, "fmi2SetBoolean") != fmi2OK) return fmi2Error;
        inst->s.V[vr[k]] = v;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     const fmi2String value[])
{
    Instance *inst = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        int slot = string_slot(vr[k]);
        if (check_vr(inst, vr[k], 'S', "fmi2SetString") != fmi2OK || slot < 0) return fmi2Error;
        if (!value[k] || strcmp(value[k], STR_START[slot]) != 0) {
            say(inst, fmi2Error, "logStatusError", "fmi2SetString: %s is compiled into this native FMU as \"%s\"",
                VNAME[vr[k]], STR_START[slot]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ stepping */
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    Instance *inst = (Instance *)c;
    (void)noSetPrior;
    if (inst->s.phase != STEPPING) {
        say(inst, fmi2Error, "logStatusError", "fmi2DoStep is allowed after fmi2ExitInitializationMode only");
        return fmi2Error;
    }
    if (!(h > 0.0) || !isfinite(h)) {
        say(inst, fmi2Error, "logStatusError", "step size %g must be positive and finite", h);
        return fmi2Error;
    }
    for (int k = 0; k < NIN; k++) inst->in[k] = inst->s.V[IN_VR[k]];
    int rc = cu_step(inst->s.S, inst->s.P, inst->in, h, inst->stats);
    if (rc != 0) {
        say(inst, fmi2Error, "logStatusError", "@UNIT@: the circuit's integrator failed between t=%g and %g "
            "(code %d: -1 a non-finite state, -2 too many internal steps, -3 step size underflow)", t, t + h, rc);
        return fmi2Error;
    }
    publish(inst);
    inst->s.time = t + h;
    int cav = inst->s.S[S_OUT + @O_CAV@] != 0.0;
    if (cav && !inst->s.cavitating)
        say(inst, fmi2Warning, "logStatusWarning", "cavitation at t=%.4f s: lowest pressure %.3f bar absolute "
            "(warning threshold %.3f bar)", t + h, inst->s.S[S_OUT + @O_MIN@] / 1e5, @CAV_THRESHOLD@ / 1e5);
    else if (!cav && inst->s.cavitating)
        say(inst, fmi2OK, "logAll", "cavitation over at t=%.4f s", t + h);
    inst->s.cavitating = cav;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)n; (void)order; (void)value;
    say((Instance *)c, fmi2Error, "logStatusError", "input derivatives are not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)n; (void)order; (void)value;
    say((Instance *)c, fmi2Error, "logStatusError", "output derivatives are not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                                    const fmi2ValueReference z[], size_t nz, const fmi2Real du[],
                                                    fmi2Real dz[])
{
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    say((Instance *)c, fmi2Error, "logStatusError", "directional derivatives are not provided");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)c; (void)s;
    *value = fmi2OK;
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (s == fmi2LastSuccessfulTime) {
        *value = ((Instance *)c)->s.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

/* ------------------------------------------------------------------ FMU state: the whole snapshot */
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *inst = (Instance *)c;
    Snapshot *copy = *state ? (Snapshot *)*state : (Snapshot *)malloc(sizeof(Snapshot));
    if (!copy) return fmi2Error;
    *copy = inst->s;
    *state = copy;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *inst = (Instance *)c;
    const Snapshot *copy = (const Snapshot *)state;
    if (!copy || copy->magic != STATE_MAGIC) {
        say(inst, fmi2Error, "logStatusError", "fmi2SetFMUstate: not a state of @UNIT@");
        return fmi2Error;
    }
    inst->s = *copy;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)c; (void)state;
    *size = sizeof(Snapshot);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    if (size != sizeof(Snapshot) || !state) {
        say((Instance *)c, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: %zu bytes given, %zu needed", size,
            sizeof(Snapshot));
        return fmi2Error;
    }
    memcpy(bytes, state, sizeof(Snapshot));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                               fmi2FMUstate *state)
{
    Snapshot *copy;
    if (size != sizeof(Snapshot) || ((const Snapshot *)(const void *)bytes)->magic != STATE_MAGIC) {
        say((Instance *)c, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: not a serialized state of @UNIT@");
        return fmi2Error;
    }
    copy = (Snapshot *)malloc(sizeof(Snapshot));
    if (!copy) return fmi2Error;
    memcpy(copy, bytes, sizeof(Snapshot));
    *state = copy;
    return fmi2OK;
}
"""
