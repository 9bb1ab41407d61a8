/* The mass steps of a chamber and of its supply line (emulator/plant/physical.py: _limit_step, _line_step,
 * _refill and the chamber's own linearly implicit step), term for term. */
#include <math.h>

#include "pn_plant.h"

/* A chamber's mass step by the exponential Euler step of its own flow: z = -h df/dm >= 0,
 * dm = h f (1 - e^-z) / z (exact while the flow is linear in the pressure). */
double pn_chamber_step(double h, double f, double j, double n, double p, double m)
{
    double z = -h * j * n * p / m;
    return z > 1e-6 ? h * f * (1.0 - exp(-z)) / z : h * f * (1.0 - 0.5 * z);
}

/* Cap a chamber's mass step so its pressure does not cross the highest (filling) or lowest (emptying)
 * pressure among what it is connected to. */
double pn_limit_step(double dm, double m, double p, double n, int to_supply, int to_exhaust, double ps,
                     double pa, double p_other, int leaks)
{
    double sources[3];
    int count = 0, i;
    double p_new, bound;
    if (to_supply)
        sources[count++] = ps;
    if (to_exhaust)
        sources[count++] = pa;
    if (leaks)
        sources[count++] = p_other;
    if (count == 0)
        return dm;
    p_new = p * pow(1.0 + dm / m, n);
    bound = sources[0];
    if (dm > 0.0) {
        for (i = 1; i < count; i++)
            if (sources[i] > bound)
                bound = sources[i];
        if (p < bound && bound < p_new)
            return m * (pow(bound / p, 1.0 / n) - 1.0);
    } else {
        for (i = 1; i < count; i++)
            if (sources[i] < bound)
                bound = sources[i];
        if (p_new < bound && bound < p)
            return m * (pow(bound / p, 1.0 / n) - 1.0);
    }
    return dm;
}

/* phi1(mu) = (e^mu - 1) / mu, its series near 0 */
static double phi1(double mu)
{
    return fabs(mu) > 1e-8 ? (exp(mu) - 1.0) / mu : 1.0 + 0.5 * mu;
}

/* One step of a chamber and its supply line together: the exponential Euler step h phi1(h J) f of the
 * pair linearised about the step's start (Sylvester's formula on the 2 x 2 compartmental Jacobian). */
void pn_line_step(double h, double ps, double pl, double ml, const pn_orifice *line, double ws,
                  const pn_orifice *sup, double pc, double mc, double n, double f_rest, double j_rest,
                  double *d_line, double *d_ch)
{
    double j_reg, q_reg = pn_port_flow(ps, pl, line, &j_reg);
    double q = 0.0, da = 0.0, db = 0.0;
    double f1, f2, k_line, k_ch, a, b, c, d, half_tr, disc, m11, m12, m21, m22, dl;
    if (ws != 0.0) {
        q = pn_flow_between(pl, pc, sup, &da, &db);
        q = ws * q;
        da = ws * da;
        db = ws * db;
    }
    f1 = q_reg - q;
    f2 = q + f_rest;
    k_line = h * pl / ml;
    k_ch = h * n * pc / mc;
    a = (j_reg - da) * k_line; /* h J */
    b = -db * k_ch;
    c = da * k_line;
    d = (db + j_rest) * k_ch;
    half_tr = 0.5 * (a + d);
    disc = 0.25 * (a - d) * (a - d) + b * c;
    disc = sqrt(disc > 0.0 ? disc : 0.0);
    if (disc > 1e-9 * (1.0 + fabs(half_tr))) {
        double mu1 = half_tr + disc, mu2 = half_tr - disc;
        double p1 = phi1(mu1), p2 = phi1(mu2);
        double k1 = p1 / (mu1 - mu2);
        double k2 = p2 / (mu2 - mu1);
        m11 = k1 * (a - mu2) + k2 * (a - mu1);
        m22 = k1 * (d - mu2) + k2 * (d - mu1);
        m12 = (k1 + k2) * b;
        m21 = (k1 + k2) * c;
    } else { /* a double eigenvalue: phi1(A) = phi1(mu) I + phi1'(mu) (A - mu I) */
        double mu = half_tr;
        double e = exp(mu);
        double p = fabs(mu) > 1e-8 ? (e - 1.0) / mu : 1.0 + 0.5 * mu;
        double dp = fabs(mu) > 1e-5 ? (e * (mu - 1.0) + 1.0) / (mu * mu) : 0.5 + mu / 3.0;
        m11 = p + dp * (a - mu);
        m22 = p + dp * (d - mu);
        m12 = dp * b;
        m21 = dp * c;
    }
    dl = h * (m11 * f1 + m12 * f2);
    *d_ch = h * (m21 * f1 + m22 * f2);
    if (ml + dl > ml * ps / pl) /* the line never fills past the regulator's pressure */
        dl = ml * (ps / pl - 1.0);
    *d_line = dl;
}

/* A supply line's mass after h of refilling from the regulator alone (its valve shut). */
double pn_refill(double ml, double pl, double ps, const pn_orifice *line, double h)
{
    double dq, q, z, dm, full;
    if (pl >= ps)
        return ml;
    q = pn_port_flow(ps, pl, line, &dq);
    z = -h * dq * pl / ml;
    dm = z > 1e-6 ? h * q * (1.0 - exp(-z)) / z : h * q * (1.0 - 0.5 * z);
    full = ml * ps / pl;
    return full < ml + dm ? full : ml + dm;
}
