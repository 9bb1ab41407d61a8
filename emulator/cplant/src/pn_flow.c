/* ISO 6358 flow through a valve port (emulator/plant/flow.py: port_flow, flow_between), term for term. */
#include <math.h>

#include "pn_plant.h"

/* Mass flow INTO a chamber at p_ch from a reservoir at p_src (negative: out of it), and its derivative
 * with respect to p_ch (always <= 0). */
double pn_port_flow(double p_src, double p_ch, const pn_orifice *o, double *d_dp_ch)
{
    double r, s, phi;
    if (p_src >= p_ch) { /* inflow: the reservoir is upstream */
        r = p_ch / p_src;
        if (r <= o->b) {
            *d_dp_ch = 0.0;
            return o->k * p_src;
        }
        if (r < o->b_lam) {
            s = (r - o->b) * o->inv_1mb;
            phi = sqrt(1.0 - s * s);
            *d_dp_ch = -o->k * s * o->inv_1mb / phi;
            return o->k * p_src * phi;
        }
        *d_dp_ch = -o->g_lam;
        return o->g_lam * (p_src - p_ch);
    }
    r = p_src / p_ch; /* outflow: the chamber is upstream */
    if (r <= o->b) {
        *d_dp_ch = -o->k;
        return -o->k * p_ch;
    }
    if (r < o->b_lam) {
        double dphi_dr;
        s = (r - o->b) * o->inv_1mb;
        phi = sqrt(1.0 - s * s);
        dphi_dr = -s * o->inv_1mb / phi;
        *d_dp_ch = -o->k * (phi - r * dphi_dr);
        return -o->k * p_ch * phi;
    }
    *d_dp_ch = -o->g_lam;
    return -o->g_lam * (p_ch - p_src);
}

/* Mass flow from a node at p_a into a node at p_b (negative: from b into a), and its derivatives with
 * respect to p_a (>= 0) and p_b (<= 0). */
double pn_flow_between(double p_a, double p_b, const pn_orifice *o, double *d_da, double *d_db)
{
    if (p_a >= p_b) {
        double r = p_b / p_a;
        if (r <= o->b) {
            *d_da = o->k;
            *d_db = 0.0;
            return o->k * p_a;
        }
        if (r < o->b_lam) {
            double s = (r - o->b) * o->inv_1mb;
            double phi = sqrt(1.0 - s * s);
            double dphi = -s * o->inv_1mb / phi;
            *d_da = o->k * (phi - r * dphi);
            *d_db = o->k * dphi;
            return o->k * p_a * phi;
        }
        *d_da = o->g_lam;
        *d_db = -o->g_lam;
        return o->g_lam * (p_a - p_b);
    }
    if (!(p_b > p_a)) { /* a NaN: neither way round is upstream, and swapping would recurse for ever */
        *d_da = NAN;
        *d_db = NAN;
        return NAN;
    }
    {
        double d_b2, d_a2;
        double q = pn_flow_between(p_b, p_a, o, &d_b2, &d_a2);
        *d_da = -d_a2;
        *d_db = -d_b2;
        return -q;
    }
}
