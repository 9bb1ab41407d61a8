/* The rod's sliding friction (emulator/plant/friction.py): the part that is not viscous, while sliding.
 * The viscous part is the integrator's (implicit); the stick/slip rule is the breakaway force. A friction
 * model added in Python gets its PN_FRICTION_* number and its case here (emulator/cplant/plant.py maps
 * the names). */
#include <math.h>

#include "pn_plant.h"

/* Magnitude (>= 0, N) of the non-viscous friction while sliding at speed = |v| > 0, m/s. */
double pn_sliding_n(const pn_plant_params *p, double speed)
{
    switch (p->friction_model) {
    case PN_FRICTION_STRIBECK:
    default: {
        /* Stribeck: Fc + (Fs - Fc) exp(-(|v| / vs)^2) */
        double q = speed * p->inv_stribeck;
        return p->coulomb + p->stribeck_drop * exp(-q * q);
    }
    }
}
