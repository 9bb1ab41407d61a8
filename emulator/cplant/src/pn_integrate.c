/* One sample of the physical plant: its substeps by the scheme of emulator/plant/physical.py (the module
 * docstring there; PhysicalPlant._integrate is the reference this follows statement for statement). */
#include <math.h>

#include "pn_plant.h"

int32_t pn_plant_abi(void) { return PN_PLANT_ABI; }

/* The three struct sizes in bytes, 10 bits each: the binding checks its layout against them. */
uint32_t pn_plant_sizes(void)
{
    return (uint32_t)sizeof(pn_plant_params) | (uint32_t)sizeof(pn_plant_state) << 10 |
           (uint32_t)sizeof(pn_substep) << 20;
}

static double power(double x, double n, int isothermal) { return isothermal ? x : pow(x, n); }

/* A rod that has reached an end stop rests there, held (the stops are inelastic). */
static void end_stop(double *x, double *v, int32_t *stuck, double stroke)
{
    *x = *x <= 0.0 ? 0.0 : stroke;
    *v = 0.0;
    *stuck = 1;
}

/* A chamber whose pressure left the safety net, put back on its edge: (pressure, mass). */
static void in_bounds(const pn_plant_params *p, double supply, double vol, double *pressure, double *mass)
{
    double q = *pressure < p->p_floor ? p->p_floor : p->ceiling_factor * supply;
    *pressure = q;
    *mass = p->rho_a * vol * pow(q / p->pa, 1.0 / p->n_poly);
}

/* Whether a mass step dm of a chamber at (p, m) must be checked against the bounds (physical.py). */
static int needs_limit(double dm, double m, double p, double src, double pa, double n, double large)
{
    double r = dm / m;
    return r > large || r < -large || (r > 0.0 && p < src && src < p * (1.0 + 2.0 * n * r)) ||
           (r < 0.0 && p > pa && pa > p * (1.0 + n * r));
}

void pn_plant_integrate(const pn_plant_params *p, pn_plant_state *s, const pn_substep *steps, int32_t n_steps)
{
    double x = s->x, v = s->v, m1 = s->m1, m2 = s->m2, ml1 = s->ml1, ml2 = s->ml2;
    int32_t stuck = s->stuck;
    const int clamped = s->clamped != 0;
    const double a1 = p->a1, a2 = p->a2, stroke = p->stroke, v01 = p->v01, v02 = p->v02;
    const double pa = p->pa, n_poly = p->n_poly, inv_rho_a = 1.0 / p->rho_a;
    const int isothermal = n_poly == 1.0;
    const double ps = s->supply;
    const double p_floor = p->p_floor, p_ceil = p->ceiling_factor * ps;
    const double pa_ar = pa * p->ar;
    const int line1 = p->has_line1 != 0, line2 = p->has_line2 != 0;
    const double kl1 = line1 ? pa * inv_rho_a / p->vline1 : 0.0;
    const double kl2 = line2 ? pa * inv_rho_a / p->vline2 : 0.0;
    const double c_pis = p->c_pis, c_rod = p->c_rod;
    const double breakaway = p->breakaway, c_visc = p->c_visc;
    const double inv_m = s->inv_mass, f_grav = s->f_grav;
    const double large = p->large_step;
    int32_t k;
    for (k = 0; k < n_steps; k++) {
        const pn_substep *st = &steps[k];
        const long n_sub = (long)st->count;
        const double h = st->h, ws1 = st->ws1, we1 = st->we1, ws2 = st->ws2, we2 = st->we2;
        /* viscous term by the stiffness-adaptive theta-method (z = h c / m) */
        const double zv = h * c_visc * inv_m;
        const double theta_v = (1.0 + 2.0 * zv) / (2.0 + 2.0 * zv);
        const double damp = 1.0 / (1.0 + theta_v * zv);
        const double keep = 1.0 - (1.0 - theta_v) * zv;
        const double hm = h * inv_m;
        const double hh = 0.5 * h;
        long i;
        /* a line behind a valve shut on the supply side refills alone over the whole stretch */
        if (line1 && ws1 == 0.0)
            ml1 = pn_refill(ml1, kl1 * ml1, ps, &p->line1, (double)n_sub * h);
        if (line2 && ws2 == 0.0)
            ml2 = pn_refill(ml2, kl2 * ml2, ps, &p->line2, (double)n_sub * h);
        for (i = 0; i < n_sub; i++) {
            double vol1, vol2, rho1, rho2, p1, p2, f1, j1, f2, j2, src1, src2, q, dq, dm1, dm2, g1, g2;
            /* drift half a step (leapfrog: the pressures and forces are taken at mid-step) */
            if (!stuck) {
                x += hh * v;
                if (x <= 0.0 || x >= stroke)
                    end_stop(&x, &v, &stuck, stroke);
            }
            vol1 = v01 + a1 * x;
            vol2 = v02 + a2 * (stroke - x);
            rho1 = m1 * inv_rho_a / vol1; /* densities relative to the atmosphere's */
            rho2 = m2 * inv_rho_a / vol2;
            p1 = pa * power(rho1, n_poly, isothermal);
            p2 = pa * power(rho2, n_poly, isothermal);
            if (p1 < p_floor || p1 > p_ceil) /* safety net only */
                in_bounds(p, ps, vol1, &p1, &m1);
            if (p2 < p_floor || p2 > p_ceil)
                in_bounds(p, ps, vol2, &p2, &m2);
            /* pneumatics: each chamber's net inflow f (kg/s) and its derivative j = df/dP */
            f1 = 0.0;
            j1 = 0.0;
            f2 = -c_rod * (p2 - pa);
            j2 = -c_rod;
            src1 = line1 ? kl1 * ml1 : ps;
            src2 = line2 ? kl2 * ml2 : ps;
            if (ws1 != 0.0 && !line1) {
                q = pn_port_flow(ps, p1, &p->sup1, &dq);
                f1 += ws1 * q;
                j1 += ws1 * dq;
            }
            if (we1 != 0.0) {
                q = pn_port_flow(pa, p1, &p->exh1, &dq);
                f1 += we1 * q;
                j1 += we1 * dq;
            }
            if (ws2 != 0.0 && !line2) {
                q = pn_port_flow(ps, p2, &p->sup2, &dq);
                f2 += ws2 * q;
                j2 += ws2 * dq;
            }
            if (we2 != 0.0) {
                q = pn_port_flow(pa, p2, &p->exh2, &dq);
                f2 += we2 * q;
                j2 += we2 * dq;
            }
            /* the masses' steps: alone, or with the line where the valve draws from one */
            if (line1 && ws1 != 0.0) {
                double dml1;
                pn_line_step(h, ps, src1, ml1, &p->line1, ws1, &p->sup1, p1, m1, n_poly, f1, j1, &dml1, &dm1);
                ml1 += dml1;
            } else {
                dm1 = pn_chamber_step(h, f1, j1, n_poly, p1, m1);
            }
            if (line2 && ws2 != 0.0) {
                double dml2;
                pn_line_step(h, ps, src2, ml2, &p->line2, ws2, &p->sup2, p2, m2, n_poly, f2, j2, &dml2, &dm2);
                ml2 += dml2;
            } else {
                dm2 = pn_chamber_step(h, f2, j2, n_poly, p2, m2);
            }
            /* piston leak, linearly implicit in P1 - P2 and the same mass out of 1 as into 2 */
            if (c_pis != 0.0) {
                double dm_leak = h * c_pis * (p1 - p2) / (1.0 + h * c_pis * n_poly * (p1 / m1 + p2 / m2));
                dm1 -= dm_leak;
                dm2 += dm_leak;
            }
            /* no step may carry a chamber past the pressure of what it is connected to */
            if (needs_limit(dm1, m1, p1, src1, pa, n_poly, large))
                dm1 = pn_limit_step(dm1, m1, p1, n_poly, ws1 > 0.0, we1 > 0.0, src1, pa, p2, c_pis > 0.0);
            if (needs_limit(dm2, m2, p2, src2, pa, n_poly, large))
                dm2 = pn_limit_step(dm2, m2, p2, n_poly, ws2 > 0.0, we2 > 0.0 || c_rod > 0.0, src2, pa, p1,
                                    c_pis > 0.0);
            /* the force acts with the pressures at mid-step: masses half-way through their update */
            g1 = 1.0 + 0.5 * dm1 / m1;
            g2 = 1.0 + 0.5 * dm2 / m2;
            p1 *= power(g1, n_poly, isothermal);
            p2 *= power(g2, n_poly, isothermal);
            m1 += dm1;
            m2 += dm2;
            if (clamped)
                continue;
            {
                /* kick: v over the whole step, the viscous term implicit; stick/slip by the breakaway
                 * force and a projection onto v = 0 at a sign change */
                double f_net = p1 * a1 - p2 * a2 - pa_ar + f_grav;
                if (stuck) { /* at a stop, a force into it only presses the rod against it */
                    if (f_net > breakaway && x < stroke) {
                        v = hm * (f_net - breakaway) * damp;
                        stuck = 0;
                    } else if (f_net < -breakaway && x > 0.0) {
                        v = hm * (f_net + breakaway) * damp;
                        stuck = 0;
                    }
                } else if (v > 0.0) {
                    v = (v * keep + hm * (f_net - pn_sliding_n(p, v))) * damp;
                    if (v <= 0.0) {
                        v = 0.0;
                        stuck = 1;
                    }
                } else {
                    v = (v * keep + hm * (f_net + pn_sliding_n(p, -v))) * damp;
                    if (v >= 0.0) {
                        v = 0.0;
                        stuck = 1;
                    }
                }
            }
            /* drift the second half step */
            if (!stuck) {
                x += hh * v;
                if (x <= 0.0 || x >= stroke)
                    end_stop(&x, &v, &stuck, stroke);
            }
        }
    }
    s->x = x;
    s->v = v;
    s->m1 = m1;
    s->m2 = m2;
    s->ml1 = ml1;
    s->ml2 = ml2;
    s->stuck = stuck;
    pn_plant_outputs(p, s);
}

/* The true outputs the sensors read: position in mm, F = P1 A1 - P2 A2 - Pa Ar with the pressures by the
 * gas law (emulator/plant/flow.py, pressure_pa). */
void pn_plant_outputs(const pn_plant_params *p, pn_plant_state *s)
{
    double vol1 = p->v01 + p->a1 * s->x;
    double vol2 = p->v02 + p->a2 * (p->stroke - s->x);
    double p1 = p->pa * pow(s->m1 / (p->rho_a * vol1), p->n_poly);
    double p2 = p->pa * pow(s->m2 / (p->rho_a * vol2), p->n_poly);
    s->position_mm = s->x * 1000.0;
    s->force_n = p1 * p->a1 - p2 * p->a2 - p->pa * p->ar;
}
