/* ---------------------------------------------------------------------------------------
 * CraneHydraulics' whole unit step in C: units.hydraulics.crane_circuit.CraneHydraulicsModel
 * (make_state, step_values, _update_outputs, CraneHydraulicsParams.start_pressures) over the
 * generated kernel above. The Python model is the reference this is tested against
 * (tests/test_hydraulics_native.py); docs/architecture.md, "The hydraulic units in C".
 *
 * S, the unit's whole state: x (S_X), the graph inputs held over the last step (S_U), the
 * integrator's proposed step (S_H), three valve drivers (S_DRV) and the outputs (S_OUT).
 * P, its constants: rtol, the internal step limit, the absolute tolerances, then P_*.
 * ------------------------------------------------------------------------------------- */
static void start_state(const double *P, double *x)
{
    double p0 = P[P_ROD_P0];
    x[X_PUMP_LINE_VOLUME_E] = P[P_LS_MARGIN];
    x[X_BOOM_CYL_A_VOLUME_E] = (P[P_BOOM_F0] + p0 * P[P_BOOM_AREA_B]) / P[P_BOOM_AREA_A];
    x[X_BOOM_CYL_B_VOLUME_E] = p0;
    x[X_JIB_CYL_A_VOLUME_E] = (P[P_JIB_F0] + p0 * P[P_JIB_AREA_B]) / P[P_JIB_AREA_A];
    x[X_JIB_CYL_B_VOLUME_E] = p0;
    double dp = P[P_SLEW_T0] / P[P_SLEW_RING];
    x[X_SLEW_A_VOLUME_E] = p0 + py_max(dp, 0.0);
    x[X_SLEW_B_VOLUME_E] = p0 + py_max(-dp, 0.0);
}

static void graph_inputs(const double *P, double *u, double boom_velocity, double jib_velocity, double slew_rate,
                         double boom_stroke, double jib_stroke, const double *boom, const double *jib,
                         const double *slew)
{
    u[U_BOOM_CYL_VELOCITY] = boom_velocity;
    u[U_JIB_CYL_VELOCITY] = jib_velocity;
    u[U_SLEW_RATE] = slew_rate;
    /* the multibody end stops are soft (millimetres of overshoot): the oil volume stops at the stop */
    u[U_BOOM_CYL_STROKE] = py_min(py_max(boom_stroke, 0.0), P[P_BOOM_STROKE]);
    u[U_JIB_CYL_STROKE] = py_min(py_max(jib_stroke, 0.0), P[P_JIB_STROKE]);
    u[U_BOOM_CYL_SPOOL] = boom[0];
    u[U_BOOM_CYL_SPOOL_OUT] = boom[1];
    u[U_JIB_CYL_SPOOL] = jib[0];
    u[U_JIB_CYL_SPOOL_OUT] = jib[1];
    u[U_SLEW_SPOOL] = slew[0];
    u[U_SLEW_SPOOL_OUT] = slew[1];
}

static double section_load(double spool, double p_a, double p_b)
{
    return spool > 0.0 ? p_a : (spool < 0.0 ? p_b : 0.0);
}

static void update_outputs(const double *P, double *o, const double *y, const double *u, double dt)
{
    double pp = y[Y_PUMP_PRESSURE], q = y[Y_PUMP_FLOW];
    double bpa = y[Y_BOOM_CYL_P_A], bpb = y[Y_BOOM_CYL_P_B], jpa = y[Y_JIB_CYL_P_A], jpb = y[Y_JIB_CYL_P_B];
    double spa = y[Y_SLEW_P_A], spb = y[Y_SLEW_P_B];
    o[O_BOOM_CYL_FORCE] = -y[Y_BOOM_CYL_REACTION];
    o[O_JIB_CYL_FORCE] = -y[Y_JIB_CYL_REACTION];
    o[O_SLEW_TORQUE] = -y[Y_SLEW_REACTION];
    o[O_PUMP_PRESSURE] = pp;
    o[O_PUMP_FLOW] = q;
    double power = pp * q;
    o[O_PUMP_ENERGY] += 0.5 * (o[O_PUMP_POWER] + power) * dt;
    o[O_PUMP_POWER] = power;
    o[O_BOOM_CYL_P_A] = bpa;
    o[O_BOOM_CYL_P_B] = bpb;
    o[O_JIB_CYL_P_A] = jpa;
    o[O_JIB_CYL_P_B] = jpb;
    o[O_SLEW_P_A] = spa;
    o[O_SLEW_P_B] = spb;
    double sb = u[U_BOOM_CYL_SPOOL], sj = u[U_JIB_CYL_SPOOL], ss = u[U_SLEW_SPOOL];
    o[O_BOOM_CYL_SPOOL] = sb;
    o[O_JIB_CYL_SPOOL] = sj;
    o[O_SLEW_SPOOL] = ss;
    double p_min = py_min(py_min(py_min(py_min(py_min(py_min(pp, bpa), bpb), jpa), jpb), spa), spb);
    o[O_PRESSURE_MIN] = p_min;
    o[O_PRESSURE_MAX] = py_max(py_max(py_max(py_max(py_max(py_max(pp, bpa), bpb), jpa), jpb), spa), spb);
    o[O_CAVITATION] = p_min < P[P_CAVITATION] ? 1.0 : 0.0;
    /* the pump's set point: pump_set_pressure(pump, load_sense_pressure(p_tank, sections)) */
    double ls = py_max(py_max(py_max(0.0, section_load(sb, bpa, bpb)), section_load(sj, jpa, jpb)),
                       section_load(ss, spa, spb));
    o[O_PUMP_SET_PRESSURE] = py_min(ls + P[P_LS_MARGIN], P[P_PRESSURE_MAX]);
}

int cu_start_state(const double *P, double *x) { start_state(P, x); return 0; }

int cu_start(double *S, const double *P, const double *in)
{
    double *x = S + S_X, *u = S + S_U, *drv = S + S_DRV, *o = S + S_OUT, y[NY + 1];
    const double closed[2] = {0.0, 0.0};
    memset(S, 0, sizeof(double) * NS);
    start_state(P, x);
    /* the drivers' filtered pressures start at the start pressures, their last readings at 0 */
    drv[0 * DRV_SIZE + 2] = x[X_BOOM_CYL_A_VOLUME_E];
    drv[0 * DRV_SIZE + 3] = x[X_BOOM_CYL_B_VOLUME_E];
    drv[1 * DRV_SIZE + 2] = x[X_JIB_CYL_A_VOLUME_E];
    drv[1 * DRV_SIZE + 3] = x[X_JIB_CYL_B_VOLUME_E];
    drv[2 * DRV_SIZE + 2] = x[X_SLEW_A_VOLUME_E];
    drv[2 * DRV_SIZE + 3] = x[X_SLEW_B_VOLUME_E];
    graph_inputs(P, u, in[I_BOOM_CYL_VELOCITY], in[I_JIB_CYL_VELOCITY], in[I_SLEW_RATE], in[I_BOOM_CYL_STROKE],
                 in[I_JIB_CYL_STROKE], closed, closed, closed);
    eval_outputs(x, u, y);
    update_outputs(P, o, y, u, 0.0);
    return 0;
}

int cu_step(double *S, const double *P, const double *in, double dt, long *stats)
{
    double saved[NS], y[NY + 1], boom[2], jib[2], slew[2];
    double *x = S + S_X, *u = S + S_U, *drv = S + S_DRV, *o = S + S_OUT;
    const double *vb = P + P_DRV_BOOM, *vj = P + P_DRV_JIB, *vs = P + P_DRV_SLEW;
    memcpy(saved, S, sizeof saved);
    driver_advance(drv + 0 * DRV_SIZE, vb, P[P_TANK],
                   spool_reference(in[I_BOOM_CYL_VELOCITY_REF], P[P_BOOM_RATED]), dt, &boom[0], &boom[1]);
    driver_advance(drv + 1 * DRV_SIZE, vj, P[P_TANK],
                   spool_reference(in[I_JIB_CYL_VELOCITY_REF], P[P_JIB_RATED]), dt, &jib[0], &jib[1]);
    driver_advance(drv + 2 * DRV_SIZE, vs, P[P_TANK],
                   spool_reference(in[I_SLEW_RATE_REF], P[P_SLEW_RATED]), dt, &slew[0], &slew[1]);
    graph_inputs(P, u, in[I_BOOM_CYL_VELOCITY], in[I_JIB_CYL_VELOCITY], in[I_SLEW_RATE], in[I_BOOM_CYL_STROKE],
                 in[I_JIB_CYL_STROKE], boom, jib, slew);
    int rc = cs_step(x, u, dt, S + S_H, P[P_RTOL], P + P_ATOL, (long)P[P_MAXSTEPS], stats, y);
    if (rc != 0) {
        memcpy(S, saved, sizeof saved);
        return rc;
    }
    update_outputs(P, o, y, u, dt);
    driver_observe(drv + 0 * DRV_SIZE, vb, o[O_BOOM_CYL_P_A], o[O_BOOM_CYL_P_B], dt);
    driver_observe(drv + 1 * DRV_SIZE, vj, o[O_JIB_CYL_P_A], o[O_JIB_CYL_P_B], dt);
    driver_observe(drv + 2 * DRV_SIZE, vs, o[O_SLEW_P_A], o[O_SLEW_P_B], dt);
    return 0;
}
