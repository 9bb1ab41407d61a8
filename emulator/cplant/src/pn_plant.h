/* The physical plant's integrator in C: the same equations, the same scheme and the same operation order
 * as emulator/plant/physical.py (its module docstring states them), so that both give the same results to
 * rounding. Python builds everything that is computed once per plant or once per distinct valve command
 * (the flow paths of emulator/plant/paths.py, the valve schedule of emulator/plant/valves.py) and hands
 * this code flat structs; this code runs what costs per substep.
 *
 * One concept per file, as the Python modules: pn_flow.c (ISO 6358 port flow, emulator/plant/flow.py),
 * pn_friction.c (emulator/plant/friction.py), pn_chamber.c (the chambers' and lines' mass steps),
 * pn_integrate.c (one sample's substeps: the leapfrog and the kick). */
#ifndef PN_PLANT_H
#define PN_PLANT_H

#include <stdint.h>

#define PN_PLANT_ABI 1 /* bumped whenever a struct below changes: the binding checks it */

/* One flow path's precomputed constants (emulator/plant/flow.py, Orifice). */
typedef struct {
    double k;       /* choked mass flow per Pa of upstream pressure, kg/(s Pa) */
    double b;       /* critical pressure ratio */
    double inv_1mb; /* 1 / (1 - b) */
    double b_lam;   /* ratio above which the flow is laminar */
    double g_lam;   /* laminar conductance, kg/(s Pa) */
} pn_orifice;

enum { PN_FRICTION_STRIBECK = 0 };

/* What stays fixed for a plant's life (filled once from the parameter set). */
typedef struct {
    double a1, a2, ar;       /* piston areas and rod cross-section, m^2 */
    double stroke;           /* m */
    double v01, v02;         /* dead volumes, m^3 */
    double pa;               /* atmosphere, Pa */
    double rho_a;            /* atmosphere's density, kg/m^3 */
    double n_poly;           /* polytropic exponent */
    double p_floor;          /* pressure safety net's floor, Pa */
    double ceiling_factor;   /* its ceiling, a multiple of the supply */
    double large_step;       /* a mass step beyond this fraction is checked against the bounds */
    pn_orifice sup1, exh1, sup2, exh2;
    pn_orifice line1, line2; /* regulator -> line restriction (used where has_line) */
    double vline1, vline2;   /* line volumes, m^3 (0: none) */
    int32_t has_line1, has_line2;
    double c_pis, c_rod;     /* leak conductances, kg/(s Pa) */
    int32_t friction_model;  /* PN_FRICTION_* */
    int32_t reserved;
    double breakaway;        /* N */
    double c_visc;           /* N s/m */
    double coulomb;          /* N */
    double stribeck_drop;    /* Fs - Fc, N */
    double inv_stribeck;     /* 1 / vs, s/m */
} pn_plant_params;

/* The state between samples, and what the fixture changes at run time. */
typedef struct {
    double x, v;             /* m, m/s */
    double m1, m2;           /* chamber air masses, kg */
    double ml1, ml2;         /* line air masses, kg */
    int32_t stuck, clamped;
    double inv_mass;         /* 1 / (moving mass + payload) */
    double f_grav;           /* gravity force along +x, N */
    double supply;           /* regulator pressure, Pa */
    double position_mm;      /* outputs after the last sample (pn_plant_outputs) */
    double force_n;
} pn_plant_state;

/* One run of substeps alike (emulator/plant/valves.py, Substep): count, length, the four path weights. */
typedef struct {
    double count, h, ws1, we1, ws2, we2;
} pn_substep;

/* pn_flow.c */
double pn_port_flow(double p_src, double p_ch, const pn_orifice *o, double *d_dp_ch);
double pn_flow_between(double p_a, double p_b, const pn_orifice *o, double *d_da, double *d_db);

/* pn_friction.c */
double pn_sliding_n(const pn_plant_params *p, double speed);

/* pn_chamber.c */
double pn_limit_step(double dm, double m, double p, double n, int to_supply, int to_exhaust, double ps,
                     double pa, double p_other, int leaks);
void pn_line_step(double h, double ps, double pl, double ml, const pn_orifice *line, double ws,
                  const pn_orifice *sup, double pc, double mc, double n, double f_rest, double j_rest,
                  double *d_line, double *d_ch);
double pn_refill(double ml, double pl, double ps, const pn_orifice *line, double h);
double pn_chamber_step(double h, double f, double j, double n, double p, double m);

/* pn_integrate.c */
int32_t pn_plant_abi(void);
uint32_t pn_plant_sizes(void);
void pn_plant_integrate(const pn_plant_params *p, pn_plant_state *s, const pn_substep *steps, int32_t n);
void pn_plant_outputs(const pn_plant_params *p, pn_plant_state *s);

#endif
