/* ---------------------------------------------------------------------------------------
 * Valve driver of one section in C: the spool lags, the meter-out command, the dynamic
 * pressure feedback and the filtered line pressures of units.hydraulics.components
 * (SpoolLag, meter_out_command, ValveDriver, spool_reference). The Python classes are the
 * reference; tests/test_hydraulics_native.py holds this copy to them step by step. Every
 * min/max is Python's (the first argument wins a tie) and every expression keeps Python's
 * order of operations, so both give the same doubles.
 * ------------------------------------------------------------------------------------- */
#define CLOSED_BELOW 1.0e-3 /* SpoolLag.closed_below */

/* driver state: [0] meter-in spool, [1] meter-out spool, [2] filtered p_a, [3] filtered p_b,
 * [4] p_a at the end of the last step, [5] p_b at the end of the last step */
#define DRV_SIZE 6
/* driver parameters: [0] spool time constant, [1] rated drop, [2] overrun margin,
 * [3] pressure feedback (1/Pa), [4] pressure filter time */
#define DRVP_SIZE 5

static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

static double spool_reference(double demand, double rated)
{
    if (!isfinite(demand)) return 0.0;
    return py_max(-1.0, py_min(1.0, demand / rated));
}

static double lag_advance(double *position, double reference, double h, double tau)
{
    double s0 = *position, e = exp(-h / tau);
    *position = reference + (s0 - reference) * e;
    double mean = reference + (s0 - reference) * tau / h * (1.0 - e);
    if (fabs(reference) < CLOSED_BELOW) {
        if (fabs(*position) < CLOSED_BELOW) *position = 0.0;
        if (fabs(mean) < CLOSED_BELOW) mean = 0.0;
    }
    return mean;
}

static double meter_out_command(double spool, double outlet_drop, double rated_drop, double margin)
{
    if (spool == 0.0) return 0.0;
    double scale = (1.0 + margin) * (outlet_drop > rated_drop ? sqrt(rated_drop / outlet_drop) : 1.0);
    return copysign(py_min(1.0, fabs(spool) * scale), spool);
}

static void driver_advance(double *d, const double *v, double p_tank, double reference, double h,
                           double *in_mean, double *out_mean)
{
    if (reference == 0.0 && d[0] == 0.0 && d[1] == 0.0) {
        d[0] = d[1] = 0.0;
        *in_mean = *out_mean = 0.0;
        return;
    }
    double inlet, inlet_now, outlet, outlet_now;
    if (reference > 0.0) { inlet = d[2]; inlet_now = d[4]; outlet = d[3]; outlet_now = d[5]; }
    else { inlet = d[3]; inlet_now = d[5]; outlet = d[2]; outlet_now = d[4]; }
    double in_ref = reference, out_ref = meter_out_command(reference, outlet - p_tank, v[1], v[2]);
    double k = v[3];
    if (k != 0.0 && reference != 0.0) {
        in_ref *= py_max(0.0, 1.0 - k * (inlet_now - inlet));
        out_ref = copysign(py_min(1.0, fabs(out_ref) * py_max(0.0, 1.0 + k * (outlet_now - outlet))), out_ref);
    }
    *in_mean = lag_advance(&d[0], in_ref, h, v[0]);
    *out_mean = lag_advance(&d[1], out_ref, h, v[0]);
}

static void driver_observe(double *d, const double *v, double p_a, double p_b, double h)
{
    double a = 1.0 - exp(-h / v[4]);
    d[2] += a * (p_a - d[2]);
    d[3] += a * (p_b - d[3]);
    d[4] = p_a;
    d[5] = p_b;
}
