/* pn_pfc.c: the PFC-O law and its observer in fixed point (emulator/firmware/pfc.py, pfc_fixed.py;
 * eq 15-23 of docs/paper.md). */
#include "pn_board_parts.h"

/* Bumpless reset at measured output y = y_num / y_den after the command u_num / u_den. */
void pn_pfc_reset(pn_pfc_t *c, int64_t y_num, int64_t y_den, int64_t u_num, int64_t u_den)
{
    pn_q_t x = 0;
    if (c->offset_free) {
        /* the model's rest state for u_prev: x_i = u_prev / A(1), A(1) = a_sum 10^-7 */
        if (c->a_sum != 0) {
            x = pn_q_ratio(u_num * A_ONE, u_den * c->a_sum);
        }
    } else if (c->b_sum != 0) {
        /* the rest state showing y: x_i = y / B(1), B(1) = b_sum 10^-9 */
        x = pn_q_ratio(y_num * B_ONE, y_den * c->b_sum);
    }
    c->x[0] = c->x[1] = c->x[2] = x;
}

static pn_q_t dot3(const pn_gain_t *g, const pn_q_t *x)
{
    return pn_q_add(pn_q_add(pn_q_mul(g[0], x[0]), pn_q_mul(g[1], x[1])), pn_q_mul(g[2], x[2]));
}

pn_q_t pn_pfc_output(const pn_pfc_t *c, pn_q_t r, pn_q_t y)
{
    if (c->offset_free) {
        return pn_q_sub(pn_q_mul(c->pc, pn_q_sub(r, y)), dot3(c->g, c->x));
    }
    return pn_q_sub(pn_q_mul(c->pc, r), dot3(c->kc, c->x));
}

void pn_pfc_update(pn_pfc_t *c, pn_q_t u, pn_q_t y)
{
    /* the new states from the old, the last first (each reads the one before it, not yet replaced): no
     * copies of the old states on the stack, which the tick's deepest call path goes through */
    pn_q_t nx1 = pn_q_add(dot3(c->f, c->x), u);
    pn_q_t innovation;
    if (c->offset_free) {
        c->x[2] = c->x[1];
        c->x[1] = c->x[0];
        c->x[0] = nx1;
        return;
    }
    innovation = pn_q_sub(y, dot3(c->b, c->x));
    c->x[2] = pn_q_add(c->x[1], pn_q_mul(c->k[2], innovation));
    c->x[1] = pn_q_add(c->x[0], pn_q_mul(c->k[1], innovation));
    c->x[0] = pn_q_add(nx1, pn_q_mul(c->k[0], innovation));
}
