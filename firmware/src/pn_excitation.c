/* pn_excitation.c: the PRBS and square-wave generators of excitation mode (emulator/firmware/excitation.py). */
#include "pn_board_parts.h"

static uint8_t parity16(uint16_t v)
{
    v ^= (uint16_t)(v >> 8);
    v ^= (uint16_t)(v >> 4);
    v ^= (uint16_t)(v >> 2);
    v ^= (uint16_t)(v >> 1);
    return (uint8_t)(v & 1u);
}

static uint16_t prbs_mask(uint8_t bits)
{
    return (uint16_t)(bits >= 16u ? 0xFFFFu : (uint16_t)((1u << bits) - 1u));
}

uint8_t pn_prbs_seed_valid(uint32_t seed, uint32_t bits)
{
    return (uint8_t)((seed & prbs_mask((uint8_t)bits)) != 0u);
}

void pn_prbs_start(pn_prbs_t *g, uint16_t seed, uint8_t bits, uint16_t hold, int16_t amplitude,
                       int16_t offset)
{
    g->feedback = pn_flash_u16(&pn_prbs_feedback[bits]);
    g->top = (uint8_t)(bits - 1u);
    g->state = (uint16_t)(seed & prbs_mask(bits));
    g->hold = hold;
    g->remaining = 0;
    g->high = (int16_t)(offset + amplitude);
    g->low = (int16_t)(offset - amplitude);
    g->level = g->low;
}

int16_t pn_prbs_next(pn_prbs_t *g)
{
    if (g->remaining == 0u) {
        uint16_t state = g->state;
        uint8_t bit = (uint8_t)(state & 1u);
        g->state = (uint16_t)((state >> 1) | ((uint16_t)parity16((uint16_t)(state & g->feedback)) << g->top));
        g->level = bit ? g->high : g->low;
        g->remaining = g->hold;
    }
    g->remaining--;
    return g->level;
}

void pn_square_start(pn_square_t *g, uint16_t period, int16_t amplitude, int16_t offset, uint16_t high)
{
    g->high_ticks = high ? high : (uint16_t)(period - period / 2u);
    g->period = period;
    g->phase = 0;
    g->high = (int16_t)(offset + amplitude);
    g->low = (int16_t)(offset - amplitude);
}

int16_t pn_square_next(pn_square_t *g)
{
    int16_t level = g->phase < g->high_ticks ? g->high : g->low;
    g->phase++;
    if (g->phase == g->period) {
        g->phase = 0;
    }
    return level;
}

uint8_t pn_square_valid(uint32_t period, uint32_t high)
{
    return (uint8_t)(period >= 2u && high < period);
}
