/* ---------------------------------------------------------------------------------------
 * WinchHydraulics' whole unit step in C: units.hydraulics.winch_circuit.WinchHydraulicsModel
 * (make_state, _charge_line_a, step_values, _update_outputs) and BrakeState over the
 * generated kernel above. The Python model is the reference this is tested against
 * (tests/test_hydraulics_native.py); docs/architecture.md, "The hydraulic units in C".
 *
 * S: x (S_X), the graph inputs (S_U), the proposed step (S_H), the valve driver (S_DRV), the
 * brake engagement (S_BRAKE), line A charged (S_CHARGED, 0/1) and the outputs (S_OUT).
 * ------------------------------------------------------------------------------------- */
static void start_state(const double *P, double *x)
{
    x[X_PUMP_LINE_VOLUME_E] = P[P_LS_MARGIN];
    x[X_MOTOR_A_VOLUME_E] = P[P_LINE_P0];
    x[X_MOTOR_B_VOLUME_E] = P[P_LINE_P0];
    x[X_DRUM_P] = 0.0;
    x[X_WIRE_LENGTH] = P[P_WIRE_LENGTH0];
}

static void graph_inputs(double *u, double tension, const double *spool, double brake)
{
    u[U_WIRE_TENSION] = tension;
    u[U_WINCH_SPOOL] = spool[0];
    u[U_WINCH_SPOOL_OUT] = spool[1];
    u[U_BRAKE] = brake;
}

static void update_outputs(const double *P, double *o, const double *y, const double *u, double engagement,
                           double dt)
{
    double pa = y[Y_MOTOR_P_A], pb = y[Y_MOTOR_P_B], pp = y[Y_PUMP_PRESSURE], q = y[Y_PUMP_FLOW];
    o[O_WIRE_LENGTH] = y[Y_WIRE_LENGTH];
    o[O_WIRE_LENGTH_RATE] = y[Y_WIRE_LENGTH_RATE];
    o[O_DRUM_SPEED] = y[Y_DRUM_SPEED];
    o[O_MOTOR_P_A] = pa;
    o[O_MOTOR_P_B] = pb;
    o[O_MOTOR_TORQUE] = P[P_MOTOR_DISPLACEMENT] * (pa - pb);
    o[O_PUMP_PRESSURE] = pp;
    o[O_PUMP_FLOW] = q;
    double power = pp * q;
    o[O_PUMP_ENERGY] += 0.5 * (o[O_PUMP_POWER] + power) * dt;
    o[O_PUMP_POWER] = power;
    double spool = u[U_WINCH_SPOOL];
    o[O_VALVE_SPOOL] = spool;
    o[O_BRAKE_ENGAGED] = engagement;
    /* pump_set_pressure(pump, load_sense_pressure(p_tank, [(spool, pa, pb)])) */
    o[O_PUMP_SET_PRESSURE] = py_min(py_max(0.0, spool > 0.0 ? pa : (spool < 0.0 ? pb : 0.0)) + P[P_LS_MARGIN],
                                    P[P_PRESSURE_MAX]);
    double p_min = py_min(py_min(pp, pa), pb);
    o[O_PRESSURE_MIN] = p_min;
    o[O_PRESSURE_MAX] = py_max(py_max(pp, pa), pb);
    o[O_CAVITATION] = p_min < P[P_CAVITATION] ? 1.0 : 0.0;
}

/* BrakeState.advance: the engagement's first-order lag towards target; returns its mean over h */
static double brake_advance(double *engagement, double target, double h, double apply_time, double release_time)
{
    double b0 = *engagement;
    if (b0 == target) {
        *engagement = target;
        return target;
    }
    double tau = target > b0 ? apply_time : release_time;
    double e = exp(-h / tau);
    *engagement = target + (b0 - target) * e;
    return target + (b0 - target) * tau / h * (1.0 - e);
}

int cu_start_state(const double *P, double *x) { start_state(P, x); return 0; }

int cu_start(double *S, const double *P, const double *in)
{
    double *x = S + S_X, *u = S + S_U, *drv = S + S_DRV, *o = S + S_OUT, y[NY + 1];
    const double closed[2] = {0.0, 0.0};
    memset(S, 0, sizeof(double) * NS);
    start_state(P, x);
    drv[2] = drv[3] = P[P_LINE_P0];
    S[S_BRAKE] = 1.0;
    o[O_BRAKE_ENGAGED] = 1.0;
    graph_inputs(u, in[I_WIRE_TENSION], closed, 1.0);
    eval_outputs(x, u, y);
    update_outputs(P, o, y, u, S[S_BRAKE], 0.0);
    return 0;
}

int cu_step(double *S, const double *P, const double *in, double dt, long *stats)
{
    double saved[NS], y[NY + 1], spool[2];
    double *x = S + S_X, *u = S + S_U, *drv = S + S_DRV, *o = S + S_OUT;
    const double *v = P + P_DRV;
    double tension = in[I_WIRE_TENSION];
    memcpy(saved, S, sizeof saved);
    if (S[S_CHARGED] == 0.0) {
        /* _charge_line_a: line A holds the first step's tension, as on a winch stopped on its valve */
        double need = x[X_MOTOR_B_VOLUME_E] + py_max(tension, 0.0) * 0.5 * P[P_DRUM_DIAMETER] / P[P_DRUM_DISPLACEMENT];
        if (need > x[X_MOTOR_A_VOLUME_E]) {
            x[X_MOTOR_A_VOLUME_E] = need;
            S[S_H] = 0.0; /* a new state: the integrator's step starts afresh */
            drv[2] = drv[4] = need;
        }
        S[S_CHARGED] = 1.0;
    }
    double ref = isfinite(in[I_WIRE_SPEED_REF]) ? in[I_WIRE_SPEED_REF] : 0.0;
    double length = o[O_WIRE_LENGTH];
    /* limit switches: no paying in at the shortest length, no paying out at the longest */
    if ((ref < 0.0 && length <= P[P_WIRE_LENGTH_MIN]) || (ref > 0.0 && length >= P[P_WIRE_LENGTH_MAX])) ref = 0.0;
    int demand = fabs(ref) > P[P_SPEED_DEADBAND];
    if (S[S_BRAKE] > 0.5)
        drv[2] = py_max(drv[2], drv[3] + tension * 0.5 * P[P_DRUM_DIAMETER] / P[P_DRUM_DISPLACEMENT]);
    double brake = brake_advance(&S[S_BRAKE], demand ? 0.0 : 1.0, dt, P[P_BRAKE_APPLY], P[P_BRAKE_RELEASE]);
    int opening = demand && S[S_BRAKE] < 0.1;
    driver_advance(drv, v, P[P_TANK], opening ? spool_reference(-ref, P[P_SPEED_RATED]) : 0.0, dt,
                   &spool[0], &spool[1]);
    graph_inputs(u, tension, spool, brake);
    int rc = cs_step(x, u, dt, S + S_H, P[P_RTOL], P + P_ATOL, (long)P[P_MAXSTEPS], stats, y);
    if (rc != 0) {
        memcpy(S, saved, sizeof saved);
        return rc;
    }
    update_outputs(P, o, y, u, S[S_BRAKE], dt);
    driver_observe(drv, v, o[O_MOTOR_P_A], o[O_MOTOR_P_B], dt);
    return 0;
}
