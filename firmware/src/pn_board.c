/* pn_board.c: the actuator board (see pn_board.h). Each part mirrors one module of the Python firmware:
 * registers.py (the table checks), board.py (write rules, modes, the tick), pfc.py, compliance.py,
 * actuation.py, excitation.py and safety.py. */
#include "pn_board.h"

#define IDLE PNEUMO_MODE_IDLE
#define OPEN_LOOP PNEUMO_MODE_OPEN_LOOP
#define POSITION PNEUMO_MODE_POSITION
#define FORCE PNEUMO_MODE_FORCE
#define COMPLIANCE PNEUMO_MODE_COMPLIANCE
#define EXCITATION PNEUMO_MODE_EXCITATION

/* Latched faults that refuse active modes until cleared; OVERRUN is only a warning. */
#define BLOCKING_FAULTS \
    (PNEUMO_FAULT_WATCHDOG | PNEUMO_FAULT_SOFT_LIMIT | PNEUMO_FAULT_FORCE_LIMIT | PNEUMO_FAULT_SENSOR)

PN_STATIC_ASSERT(PN_ACT_I_POSITION_N == PN_ACT_I_POSITION_A1 + PN_BANK_SIZE - 1, position_bank_contiguous);
PN_STATIC_ASSERT(PN_ACT_I_FORCE_N == PN_ACT_I_FORCE_A1 + PN_BANK_SIZE - 1, force_bank_contiguous);
PN_STATIC_ASSERT(PN_ACT_I_COMPLIANCE_N == PN_ACT_I_COMPLIANCE_A1 + PN_BANK_SIZE - 1, compliance_bank_contiguous);
PN_STATIC_ASSERT(PN_ACT_POSITION_N == PN_ACT_POSITION_A1 + PN_BANK_SIZE - 1, position_bank_addresses);
PN_STATIC_ASSERT(PN_ACT_FORCE_N == PN_ACT_FORCE_A1 + PN_BANK_SIZE - 1, force_bank_addresses);
PN_STATIC_ASSERT(PN_ACT_COMPLIANCE_N == PN_ACT_COMPLIANCE_A1 + PN_BANK_SIZE - 1, compliance_bank_addresses);

/* The code below reads every bank with the POSITION bank's scales and converts with these units. */
#define A_ONE 10000000L     /* 10^PN_ACT_DEC_POSITION_A1: a bank's A(1) in raw units */
#define B_ONE 1000000000LL  /* 10^PN_ACT_DEC_POSITION_C1 */
#define FORCE_DEN 10000     /* 10^PN_FORCE_ADC_DECIMALS: force_e4 is in 10^-4 N */
#define COUNT_DECIMALS 2    /* an encoder count is 10^-2 mm */
PN_STATIC_ASSERT(PN_ACT_DEC_POSITION_A1 == 7 && PN_ACT_DEC_POSITION_C1 == 9, bank_model_units);
PN_STATIC_ASSERT(PN_FORCE_ADC_DECIMALS == 4, force_in_tenth_millinewtons);
PN_STATIC_ASSERT(PN_ACT_DEC_FORCE_A1 == PN_ACT_DEC_POSITION_A1 && PN_ACT_DEC_COMPLIANCE_KOB1 == PN_ACT_DEC_POSITION_KOB1 &&
                     PN_ACT_DEC_FORCE_PC == PN_ACT_DEC_POSITION_PC && PN_ACT_DEC_COMPLIANCE_C1 == PN_ACT_DEC_POSITION_C1,
                 banks_share_scales);
PN_STATIC_ASSERT(PN_ACT_DEC_POSITION_SETPOINT == 2 && PN_ACT_DEC_FORCE_SETPOINT == 2 &&
                     PN_ACT_DEC_COMPLIANCE_I_LIMIT == 2 && PN_ACT_DEC_FORCE_LIMIT == 2,
                 counts_and_centinewtons);

static const pn_reg_table_t act_table = {pn_act_regs, PN_ACT_REG_COUNT};

/* ---- register storage ------------------------------------------------------------------------------- */

static uint32_t reg_raw(const pn_board_t *b, uint8_t index)
{
    pn_reg_t entry;
    pn_reg_entry(&act_table, index, &entry);
    return pn_store_get(b->storage, &entry);
}

static int32_t reg_int(const pn_board_t *b, uint8_t index)
{
    uint32_t raw = reg_raw(b, index);
    return (raw & 0x80000000u) ? -(int32_t)(~raw) - 1 : (int32_t)raw;
}

static void reg_set(pn_board_t *b, uint8_t index, uint32_t raw)
{
    pn_reg_t entry;
    pn_reg_entry(&act_table, index, &entry);
    pn_store_set(b->storage, &entry, raw);
}

static int32_t clamp_i32(int32_t v, int32_t low, int32_t high)
{
    return v < low ? low : v > high ? high : v;
}

/* ---- actuation.py: dead zone, knee, limits ------------------------------------------------------------ */

/* round_pwm(deadzone_map(u, dz)) for a whole-count command u. */
static int32_t deadzone_map(int32_t u, int32_t dz)
{
    int32_t mag = u < 0 ? -u : u;
    int32_t duty;
    if (u == 0) {
        return 0;
    }
    duty = pn_round_ratio(dz * PN_PWM_MAX + mag * (PN_PWM_MAX - dz), PN_PWM_MAX);
    return u < 0 ? -duty : duty;
}

/* round_pwm(knee_map(u, dz, uk, pk)) for a whole-count command u. */
static int32_t knee_map(int32_t u, int32_t dz, int32_t uk, int32_t pk)
{
    int32_t mag = u < 0 ? -u : u;
    int32_t duty;
    if (uk <= 0) {
        return deadzone_map(u, dz);
    }
    if (u == 0) {
        return 0;
    }
    if (mag <= uk) {
        duty = pn_round_ratio(dz * uk + mag * (pk - dz), uk);
    } else {
        duty = pn_round_ratio(pk * (PN_PWM_MAX - uk) + (mag - uk) * (PN_PWM_MAX - pk), PN_PWM_MAX - uk);
    }
    return u < 0 ? -duty : duty;
}

/* The command whose map is |duty| as the fraction num / den (deadzone_unmap, knee_unmap), signed. */
static void unmap(int32_t duty, int32_t dz, int32_t uk, int32_t pk, int64_t *num, int64_t *den)
{
    int32_t mag = duty < 0 ? -duty : duty;
    if (mag <= dz) {
        *num = 0;
        *den = 1;
        return;
    }
    if (uk <= 0) {
        *num = (int64_t)(mag - dz) * PN_PWM_MAX;
        *den = PN_PWM_MAX - dz;
    } else if (mag <= pk) {
        *num = (int64_t)(mag - dz) * uk;
        *den = pk - dz;
    } else {
        *num = (int64_t)uk * (PN_PWM_MAX - pk) + (int64_t)(mag - pk) * (PN_PWM_MAX - uk);
        *den = PN_PWM_MAX - pk;
    }
    if (duty < 0) {
        *num = -*num;
    }
}

/* floor of the unmapped PWM limit: the largest whole command whose duty stays within the limit. */
static int32_t command_limit(int32_t pwm_limit, int32_t dz, int32_t uk, int32_t pk)
{
    int64_t num;
    int64_t den;
    unmap(pwm_limit, dz, uk, pk, &num, &den);
    return (int32_t)(num / den);
}

static uint8_t knee_valid(int32_t dz, int32_t uk, int32_t pk)
{
    if (uk == 0) {
        return 1;
    }
    return (uint8_t)(uk > 0 && uk < PN_PWM_MAX && dz < pk && pk < PN_PWM_MAX);
}

static int32_t q_clamp_round(pn_q_t *command, int32_t limit)
{
    pn_q_t high = pn_q_int(limit);
    if (*command > high) {
        *command = high;
    } else if (*command < -high) {
        *command = -high;
    }
    return pn_q_round(*command);
}

/* ---- pfc.py ----------------------------------------------------------------------------------------- */

/* A bank's model maps PWM to its output in mm (position) or N (force); the tick measures in encoder
 * counts (0.01 mm) and in 10^-4 N (eq 40 exactly), so the gains are decoded per count of those units:
 * output gains (b) times 10^unit_decimals, gains on the output (Pc, K_ob) divided by it. The measured
 * values then enter the law as they are read, with no conversion per tick. */
static void pfc_configure(pn_pfc_t *c, const pn_board_t *b, uint8_t base, uint8_t offset_free, uint8_t unit_decimals)
{
    uint8_t i;
    int32_t a_sum = A_ONE;
    int64_t b_sum = 0;
    c->pc = pn_gain_decimal(reg_int(b, (uint8_t)(base + PN_BANK_PC)), PN_ACT_DEC_POSITION_PC + unit_decimals);
    for (i = 0; i < 3u; i++) {
        int32_t a = reg_int(b, (uint8_t)(base + PN_BANK_A + i));
        int32_t bi = reg_int(b, (uint8_t)(base + PN_BANK_C + i));
        c->f[i] = pn_gain_decimal(-a, PN_ACT_DEC_POSITION_A1);
        c->b[i] = pn_gain_decimal(bi, PN_ACT_DEC_POSITION_C1 - unit_decimals);
        c->kc[i] = pn_gain_decimal(reg_int(b, (uint8_t)(base + PN_BANK_KC + i)), PN_ACT_DEC_POSITION_KC1);
        c->k[i] = pn_gain_decimal(reg_int(b, (uint8_t)(base + PN_BANK_KOB + i)), PN_ACT_DEC_POSITION_KOB1 + unit_decimals);
        c->g[i] = pn_gain_difference(c->kc[i], pn_gain_product(c->pc, c->b[i]));
        a_sum += a;
        b_sum += bi;
    }
    c->a_sum = a_sum;
    c->b_sum = b_sum;
    c->offset_free = offset_free;
}

/* Bumpless reset at measured output y = y_num / y_den after the command u_num / u_den. */
static void pfc_reset(pn_pfc_t *c, int64_t y_num, int64_t y_den, int64_t u_num, int64_t u_den)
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

static pn_q_t pfc_output(const pn_pfc_t *c, pn_q_t r, pn_q_t y)
{
    if (c->offset_free) {
        return pn_q_sub(pn_q_mul(c->pc, pn_q_sub(r, y)), dot3(c->g, c->x));
    }
    return pn_q_sub(pn_q_mul(c->pc, r), dot3(c->kc, c->x));
}

static void pfc_update(pn_pfc_t *c, pn_q_t u, pn_q_t y)
{
    pn_q_t x1 = c->x[0];
    pn_q_t x2 = c->x[1];
    pn_q_t nx1 = pn_q_add(dot3(c->f, c->x), u);
    pn_q_t innovation;
    if (c->offset_free) {
        c->x[0] = nx1;
        c->x[1] = x1;
        c->x[2] = x2;
        return;
    }
    innovation = pn_q_sub(y, dot3(c->b, c->x));
    c->x[0] = pn_q_add(nx1, pn_q_mul(c->k[0], innovation));
    c->x[1] = pn_q_add(x1, pn_q_mul(c->k[1], innovation));
    c->x[2] = pn_q_add(x2, pn_q_mul(c->k[2], innovation));
}

static int32_t force_e4(int16_t adc);

/* ---- compliance.py ---------------------------------------------------------------------------------- */

/* The integer units of the law (generated from protocol/firmware.py, checked there to be exact). */
#define N7_PER_KS_COUNT PN_FW_N7_PER_KS_ERROR
#define N7_PER_KI_COUNT PN_FW_N7_PER_KI_ERROR
#define N7_PER_FORCE_E4 PN_FW_N7_PER_FORCE_E4
#define N7_PER_CENTINEWTON PN_FW_N7_PER_FORCE_UNIT

static void compliance_reset(pn_compliance_t *c, int32_t error_counts, int16_t adc)
{
    int64_t integral = (int64_t)force_e4(adc) * N7_PER_FORCE_E4 - (int64_t)c->ks * error_counts * N7_PER_KS_COUNT;
    c->integral = integral > c->i_limit ? c->i_limit : integral < -c->i_limit ? -c->i_limit : integral;
    c->held = 0;
}

/* r_F in 10^-7 N for the position error in counts; updates the integrator (eq 41-42, anti-windup). */
static int64_t compliance_reference(pn_compliance_t *c, int32_t error_counts, uint8_t pwm_high, uint8_t pwm_low)
{
    int64_t proportional = (int64_t)c->ks * error_counts * N7_PER_KS_COUNT;
    int64_t candidate = c->integral + (int64_t)c->ki * error_counts * N7_PER_KI_COUNT;
    int64_t unclamped = proportional + candidate;
    int64_t reference;
    uint8_t blocked = 0;
    if (error_counts > 0) {
        blocked = (uint8_t)(pwm_high || unclamped > c->r_limit);
    } else if (error_counts < 0) {
        blocked = (uint8_t)(pwm_low || unclamped < -c->r_limit);
    }
    if (blocked) {
        c->held = 1;
    } else if (candidate > c->i_limit) {
        c->integral = c->i_limit;
        c->held = 1;
    } else if (candidate < -c->i_limit) {
        c->integral = -c->i_limit;
        c->held = 1;
    } else {
        c->integral = candidate;
        c->held = 0;
    }
    reference = proportional + c->integral;
    if (reference > c->r_limit) {
        return c->r_limit;
    }
    if (reference < -c->r_limit) {
        return -c->r_limit;
    }
    return reference;
}

/* ---- excitation.py ---------------------------------------------------------------------------------- */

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

static uint8_t prbs_seed_valid(uint32_t seed, uint32_t bits)
{
    return (uint8_t)((seed & prbs_mask((uint8_t)bits)) != 0u);
}

static void prbs_start(pn_prbs_t *g, uint16_t seed, uint8_t bits, uint16_t hold, int16_t amplitude,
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

static int16_t prbs_next(pn_prbs_t *g)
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

static void square_start(pn_square_t *g, uint16_t period, int16_t amplitude, int16_t offset, uint16_t high)
{
    g->high_ticks = high ? high : (uint16_t)(period - period / 2u);
    g->period = period;
    g->phase = 0;
    g->high = (int16_t)(offset + amplitude);
    g->low = (int16_t)(offset - amplitude);
}

static int16_t square_next(pn_square_t *g)
{
    int16_t level = g->phase < g->high_ticks ? g->high : g->low;
    g->phase++;
    if (g->phase == g->period) {
        g->phase = 0;
    }
    return level;
}

static uint8_t square_valid(uint32_t period, uint32_t high)
{
    return (uint8_t)(period >= 2u && high < period);
}

/* ---- safety.py -------------------------------------------------------------------------------------- */

static uint16_t watchdog_ticks(uint16_t ms)
{
    return (uint16_t)((ms + PN_FW_MS_PER_TICK - 1u) / PN_FW_MS_PER_TICK);
}

static uint8_t watchdog_tick(pn_board_t *b, uint8_t armed)
{
    if (!armed || b->wd_timeout == 0u) {
        b->wd_count = 0;
        return 0;
    }
    b->wd_count++;
    if (b->wd_count > b->wd_timeout) {
        b->wd_count = 0;
        return 1;
    }
    return 0;
}

/* force in units of 10^-4 N (eq 40, exact) */
static int32_t force_e4(int16_t adc)
{
    return (int32_t)(PN_FW_FORCE_E4_OFFSET - PN_FW_FORCE_E4_SLOPE * (int32_t)adc);
}

static uint8_t force_limit_exceeded(int16_t adc, uint16_t limit)
{
    int32_t f = force_e4(adc);
    int32_t l = (int32_t)limit * PN_FW_E4_PER_FORCE_UNIT;
    return (uint8_t)(limit > 0u && (f > l || f < -l));
}

static uint8_t sensor_fault(int32_t counts, int32_t previous, int16_t adc)
{
    int32_t jump = counts - previous;
    if (adc <= PNEUMO_ACT_FORCE_ADC_MIN || adc >= PNEUMO_ACT_FORCE_ADC_MAX) {
        return 1;
    }
    return (uint8_t)(jump > PN_FW_ENCODER_JUMP_COUNTS || jump < -PN_FW_ENCODER_JUMP_COUNTS);
}

static uint8_t stall_update(pn_board_t *b, int32_t counts, int32_t duty)
{
    int32_t mag = duty < 0 ? -duty : duty;
    if (counts != b->stall_last || mag <= b->deadzone) {
        b->stall_count = 0;
    } else if (b->stall_count < PN_FW_STALL_TICKS) {
        b->stall_count++;
    }
    b->stall_last = counts;
    return (uint8_t)(b->stall_count >= PN_FW_STALL_TICKS);
}

/* ---- settings decoded at write time (board.py _decode_settings, _decode_banks) ------------------------- */

static void decode_settings(pn_board_t *b)
{
    int32_t force_limit;
    b->pwm_limit = (uint8_t)reg_raw(b, PN_ACT_I_PWM_LIMIT);
    b->deadzone = (uint8_t)reg_raw(b, PN_ACT_I_PWM_DEADZONE);
    b->knee_command = (uint8_t)reg_raw(b, PN_ACT_I_POSITION_KNEE_COMMAND);
    b->knee_pwm = (uint8_t)reg_raw(b, PN_ACT_I_POSITION_KNEE_PWM);
    b->u_limit = command_limit(b->pwm_limit, b->deadzone, 0, 0);
    b->position_u_limit = command_limit(b->pwm_limit, b->deadzone, b->knee_command, b->knee_pwm);
    b->deadband = (uint16_t)reg_raw(b, PN_ACT_I_POSITION_DEADBAND);
    b->force_dither = (uint8_t)(reg_raw(b, PN_ACT_I_FORCE_PWM_DITHER) != 0u);
    b->pwm_open_loop = (int16_t)reg_int(b, PN_ACT_I_PWM_OPEN_LOOP);
    b->soft_min = (int16_t)reg_int(b, PN_ACT_I_SOFT_MIN);
    b->soft_max = (int16_t)reg_int(b, PN_ACT_I_SOFT_MAX);
    b->position_setpoint = (int16_t)reg_int(b, PN_ACT_I_POSITION_SETPOINT);
    b->force_setpoint = (int16_t)reg_int(b, PN_ACT_I_FORCE_SETPOINT);
    b->force_limit = (uint16_t)reg_raw(b, PN_ACT_I_FORCE_LIMIT);
    /* compliance: ks, kI raw; |I| and |r_F| bounds in 10^-7 N */
    b->compliance.ks = reg_int(b, PN_ACT_I_KS);
    b->compliance.ki = reg_int(b, PN_ACT_I_KI);
    b->compliance.i_limit = (int64_t)reg_int(b, PN_ACT_I_COMPLIANCE_I_LIMIT) * N7_PER_CENTINEWTON;
    force_limit = b->force_limit ? (int32_t)b->force_limit : PNEUMO_ACT_FORCE_SETPOINT_MAX;
    b->compliance.r_limit = (int64_t)force_limit * N7_PER_CENTINEWTON;
    b->wd_timeout = watchdog_ticks((uint16_t)reg_raw(b, PN_ACT_I_WATCHDOG_MS));
}

static void decode_banks(pn_board_t *b, uint8_t touched)
{
    uint8_t offset_free = (uint8_t)(reg_raw(b, PN_ACT_I_CONTROL_LAW) == PNEUMO_LAW_OFFSET_FREE);
    if ((touched & 1u) || b->pos.offset_free != offset_free) {
        pfc_configure(&b->pos, b, PN_ACT_I_POSITION_A1, offset_free, COUNT_DECIMALS);
    }
    if ((touched & 2u) || b->force.offset_free != offset_free) {
        pfc_configure(&b->force, b, PN_ACT_I_FORCE_A1, offset_free, PN_FORCE_ADC_DECIMALS);
    }
    if ((touched & 4u) || b->comp.offset_free != offset_free) {
        pfc_configure(&b->comp, b, PN_ACT_I_COMPLIANCE_A1, offset_free, PN_FORCE_ADC_DECIMALS);
    }
}

/* ---- construction ----------------------------------------------------------------------------------- */

void pn_board_init(pn_board_t *b, uint8_t address, const pn_board_identity_t *identity)
{
    uint8_t *p = (uint8_t *)b;
    size_t i;
    for (i = 0; i < sizeof *b; i++) {
        p[i] = 0;
    }
    pn_store_defaults(b->storage, &act_table);
    b->address = address;
    reg_set(b, PN_ACT_I_PROTOCOL_VERSION, ((uint32_t)PNEUMO_PROTOCOL_MAJOR << 8) | PNEUMO_PROTOCOL_MINOR);
    reg_set(b, PN_ACT_I_FIRMWARE_VERSION, ((uint32_t)identity->firmware_major << 16) |
                                               ((uint32_t)identity->firmware_minor << 8) |
                                               identity->firmware_patch);
    reg_set(b, PN_ACT_I_BOARD_ID, identity->board_id);
    reg_set(b, PN_ACT_I_CAPABILITIES, identity->capabilities);
    reg_set(b, PN_ACT_I_FIRMWARE_TARGET, identity->target);
    reg_set(b, PN_ACT_I_FIRMWARE_BUILD, identity->build);
    reg_set(b, PN_ACT_I_MODE, IDLE);
    b->mode = IDLE;
    b->generator = 0;
    decode_settings(b);
    b->pos.offset_free = b->force.offset_free = b->comp.offset_free = 0xFFu; /* force a first configure */
    decode_banks(b, 7u);
}

void pn_board_reset(pn_board_t *b, const pn_board_identity_t *identity)
{
    /* a power cycle of the board alone: what the device clock owns (the tick count and the lateness
     * registers) runs on with the bus's time, everything else returns to pn_board_init's state */
    uint32_t tick = b->tick_count;
    uint32_t last_us = reg_raw(b, PN_ACT_I_LAST_TICK_LATENESS_US);
    uint32_t max_us = reg_raw(b, PN_ACT_I_MAX_TICK_LATENESS_US);
    pn_board_init(b, b->address, identity);
    b->tick_count = tick;
    reg_set(b, PN_ACT_I_TICK, tick);
    reg_set(b, PN_ACT_I_LAST_TICK_LATENESS_US, last_us);
    reg_set(b, PN_ACT_I_MAX_TICK_LATENESS_US, max_us);
}

uint8_t pn_board_set_default(pn_board_t *b, uint8_t reg, uint32_t raw)
{
    int16_t index = pn_reg_find(&act_table, reg);
    pn_reg_t entry;
    if (index < 0) {
        return 0;
    }
    pn_reg_entry(&act_table, (uint8_t)index, &entry);
    if (!pn_reg_in_range(&entry, raw)) {
        return 0;
    }
    pn_store_set(b->storage, &entry, raw);
    pn_board_reload(b);
    return 1;
}

void pn_board_reload(pn_board_t *b)
{
    pn_board_reload_banks(b, 7u);
}

void pn_board_reload_banks(pn_board_t *b, uint8_t banks)
{
    decode_settings(b);
    decode_banks(b, banks);
}

/* ---- host requests ---------------------------------------------------------------------------------- */

/* The value of `reg` after the write: the write's own, else the current one. */
static uint32_t value_after(const pn_board_t *b, const pn_regval_t *pairs, uint8_t n, uint8_t reg,
                            uint8_t index, uint8_t *written)
{
    uint8_t i;
    for (i = 0; i < n; i++) {
        if (pairs[i].reg == reg) {
            *written = 1;
            return pairs[i].raw;
        }
    }
    *written = 0;
    return reg_raw(b, index);
}

uint8_t pn_board_check_write(const pn_board_t *b, const pn_regval_t *pairs, uint8_t n, uint8_t *reg)
{
    uint8_t i;
    uint8_t j;
    uint8_t w_min, w_max, w_period, w_high, w_dz, w_uk, w_pk, w_mode, w_clear, w_kind, w_seed, w_bits;
    uint32_t mode, clear;
    for (i = 0; i < n; i++) {
        int16_t index = pn_reg_find(&act_table, pairs[i].reg);
        pn_reg_t entry;
        *reg = pairs[i].reg;
        if (index < 0) {
            return PNEUMO_ERR_UNKNOWN_REGISTER;
        }
        pn_reg_entry(&act_table, (uint8_t)index, &entry);
        if (!(entry.flags & PN_REG_WRITABLE)) {
            return PNEUMO_ERR_READ_ONLY;
        }
        if (!pn_reg_in_range(&entry, pairs[i].raw)) {
            return PNEUMO_ERR_OUT_OF_RANGE;
        }
        for (j = 0; j < i; j++) {
            if (pairs[j].reg == pairs[i].reg) {
                return PNEUMO_ERR_BAD_VALUE;
            }
        }
        if ((entry.flags & PN_REG_IDLE_ONLY) && b->mode != IDLE) {
            return PNEUMO_ERR_WRONG_MODE;
        }
    }
    {
        int32_t soft_min = (int32_t)value_after(b, pairs, n, PN_ACT_SOFT_MIN, PN_ACT_I_SOFT_MIN, &w_min);
        int32_t soft_max = (int32_t)value_after(b, pairs, n, PN_ACT_SOFT_MAX, PN_ACT_I_SOFT_MAX, &w_max);
        if ((w_min || w_max) && soft_min > soft_max) {
            *reg = w_min ? PN_ACT_SOFT_MIN : PN_ACT_SOFT_MAX;
            return PNEUMO_ERR_BAD_VALUE;
        }
    }
    {
        uint32_t period = value_after(b, pairs, n, PN_ACT_SQUARE_PERIOD, PN_ACT_I_SQUARE_PERIOD, &w_period);
        uint32_t high = value_after(b, pairs, n, PN_ACT_SQUARE_HIGH_TICKS, PN_ACT_I_SQUARE_HIGH_TICKS, &w_high);
        if ((w_period || w_high) && !square_valid(period, high)) {
            *reg = w_high ? PN_ACT_SQUARE_HIGH_TICKS : PN_ACT_SQUARE_PERIOD;
            return PNEUMO_ERR_BAD_VALUE;
        }
    }
    {
        int32_t dz = (int32_t)value_after(b, pairs, n, PN_ACT_PWM_DEADZONE, PN_ACT_I_PWM_DEADZONE, &w_dz);
        int32_t uk = (int32_t)value_after(b, pairs, n, PN_ACT_POSITION_KNEE_COMMAND,
                                          PN_ACT_I_POSITION_KNEE_COMMAND, &w_uk);
        int32_t pk = (int32_t)value_after(b, pairs, n, PN_ACT_POSITION_KNEE_PWM, PN_ACT_I_POSITION_KNEE_PWM,
                                          &w_pk);
        if ((w_dz || w_uk || w_pk) && !knee_valid(dz, uk, pk)) {
            *reg = w_pk ? PN_ACT_POSITION_KNEE_PWM : w_uk ? PN_ACT_POSITION_KNEE_COMMAND : PN_ACT_PWM_DEADZONE;
            return PNEUMO_ERR_BAD_VALUE;
        }
    }
    mode = value_after(b, pairs, n, PN_ACT_MODE, PN_ACT_I_MODE, &w_mode);
    if (w_mode && mode != b->mode && mode != IDLE) {
        clear = value_after(b, pairs, n, PN_ACT_CLEAR_FAULTS, PN_ACT_I_CLEAR_FAULTS, &w_clear);
        if (!w_clear) {
            clear = 0;
        }
        if (b->faults & BLOCKING_FAULTS & ~clear) {
            *reg = PN_ACT_MODE;
            return PNEUMO_ERR_FAULT_ACTIVE;
        }
        if (mode == EXCITATION &&
            value_after(b, pairs, n, PN_ACT_EXC_KIND, PN_ACT_I_EXC_KIND, &w_kind) == PNEUMO_EXC_PRBS &&
            !prbs_seed_valid(value_after(b, pairs, n, PN_ACT_PRBS_SEED, PN_ACT_I_PRBS_SEED, &w_seed),
                             value_after(b, pairs, n, PN_ACT_PRBS_BITS, PN_ACT_I_PRBS_BITS, &w_bits))) {
            *reg = PN_ACT_PRBS_SEED;
            return PNEUMO_ERR_BAD_VALUE;
        }
    }
    *reg = PNEUMO_NO_REGISTER;
    return 0;
}

static void go_idle(pn_board_t *b)
{
    b->mode = IDLE;
    reg_set(b, PN_ACT_I_MODE, IDLE);
    b->pending_entry = 0;
    b->generator = 0;
    b->sat_high = b->sat_low = 0;
}

static void request_mode(pn_board_t *b, uint8_t mode)
{
    b->mode = mode;
    reg_set(b, PN_ACT_I_MODE, mode);
    if (mode == IDLE) {
        go_idle(b);
    } else {
        b->pending_entry = 1;
    }
}

uint8_t pn_board_write(pn_board_t *b, const pn_regval_t *pairs, uint8_t n, uint8_t *reg)
{
    uint8_t code = pn_board_check_write(b, pairs, n, reg);
    uint8_t touched = 0;
    uint8_t law_written = 0;
    uint8_t watchdog_written = 0;
    uint8_t mode_requested = 0;
    uint8_t mode = 0;
    uint8_t i;
    if (code != 0u) {
        return code;
    }
    for (i = 0; i < n; i++) {
        uint8_t address = pairs[i].reg;
        if (address == PN_ACT_MODE) {
            mode_requested = 1;
            mode = (uint8_t)pairs[i].raw;
            continue;
        }
        if (address == PN_ACT_CLEAR_FAULTS) {
            b->faults = (uint8_t)(b->faults & ~pairs[i].raw);
            continue;
        }
        if (address == PN_ACT_NV_COMMAND) {
            b->nv_request = (uint8_t)pairs[i].raw; /* carried out by the target (pn_nvstore.h) */
            continue;
        }
        reg_set(b, (uint8_t)pn_reg_find(&act_table, address), pairs[i].raw);
        if (address >= PN_ACT_POSITION_A1 && address <= PN_ACT_POSITION_N) touched |= 1u;
        if (address >= PN_ACT_FORCE_A1 && address <= PN_ACT_FORCE_N) touched |= 2u;
        if (address >= PN_ACT_COMPLIANCE_A1 && address <= PN_ACT_COMPLIANCE_N) touched |= 4u;
        law_written |= (uint8_t)(address == PN_ACT_CONTROL_LAW);
        watchdog_written |= (uint8_t)(address == PN_ACT_WATCHDOG_MS);
    }
    decode_settings(b);
    if (touched || law_written) {
        decode_banks(b, touched);
    }
    if (watchdog_written) {
        b->wd_count = 0;
    }
    if (mode_requested && mode != b->mode) {
        request_mode(b, mode);
    }
    return 0;
}

uint8_t pn_board_check_read(const pn_board_t *b, const uint8_t *regs, uint8_t n, uint8_t *reg)
{
    uint8_t i;
    (void)b;
    for (i = 0; i < n; i++) {
        int16_t index = pn_reg_find(&act_table, regs[i]);
        pn_reg_t entry;
        *reg = regs[i];
        if (index < 0) {
            return PNEUMO_ERR_UNKNOWN_REGISTER;
        }
        pn_reg_entry(&act_table, (uint8_t)index, &entry);
        if (!(entry.flags & PN_REG_READABLE)) {
            return PNEUMO_ERR_WRITE_ONLY;
        }
    }
    *reg = PNEUMO_NO_REGISTER;
    return 0;
}

static int16_t clamp_i16(int32_t v)
{
    return (int16_t)clamp_i32(v, -32768L, 32767L);
}

static void refresh_live(pn_board_t *b)
{
    uint8_t status = (uint8_t)(b->status & ~PNEUMO_STATUS_FAULT_ACTIVE);
    reg_set(b, PN_ACT_I_TICK, b->tick_count);
    reg_set(b, PN_ACT_I_STATUS, b->faults ? (uint8_t)(status | PNEUMO_STATUS_FAULT_ACTIVE) : status);
    reg_set(b, PN_ACT_I_FAULTS, b->faults);
    reg_set(b, PN_ACT_I_POSITION, (uint32_t)(int32_t)clamp_i16(b->position_counts));
    reg_set(b, PN_ACT_I_FORCE_ADC, (uint32_t)(int32_t)b->force_count);
    reg_set(b, PN_ACT_I_PWM_APPLIED, (uint32_t)(int32_t)b->duty);
    reg_set(b, PN_ACT_I_MODE, b->mode);
}

uint32_t pn_board_read(pn_board_t *b, uint8_t reg)
{
    int16_t index = pn_reg_find(&act_table, reg);
    if (index < 0) {
        return 0;
    }
    refresh_live(b);
    return reg_raw(b, (uint8_t)index);
}

uint8_t pn_board_handle(pn_board_t *b, const pn_frame_t *request, uint8_t *out)
{
    uint8_t code;
    uint8_t reg;
    uint8_t i;
    pn_regval_t pairs[PNEUMO_MAX_WRITE_REGISTERS];
    switch (request->type) {
    case PNEUMO_MSG_READ_REQUEST: {
        uint8_t regs[PNEUMO_MAX_READ_REGISTERS];
        for (i = 0; i < request->count; i++) {
            regs[i] = pn_frame_reg(request, i);
        }
        code = pn_board_check_read(b, regs, request->count, &reg);
        if (code != 0u) {
            return pn_encode_error_reply(out, b->address, request->seq, code, reg, b->address);
        }
        refresh_live(b);
        for (i = 0; i < request->count; i++) {
            pairs[i].reg = regs[i];
            pairs[i].raw = reg_raw(b, (uint8_t)pn_reg_find(&act_table, regs[i]));
        }
        return pn_encode_pairs(out, b->address, PNEUMO_MSG_READ_REPLY, request->seq, pairs, request->count);
    }
    case PNEUMO_MSG_WRITE_REQUEST:
        for (i = 0; i < request->count; i++) {
            pn_frame_pair(request, i, &pairs[i]);
        }
        code = pn_board_write(b, pairs, request->count, &reg);
        if (code != 0u) {
            return pn_encode_error_reply(out, b->address, request->seq, code, reg, b->address);
        }
        return pn_encode_write_reply(out, b->address, request->seq, b->tick_count);
    case PNEUMO_MSG_IDENTIFY_REQUEST: {
        pn_identity_t id;
        uint32_t firmware = reg_raw(b, PN_ACT_I_FIRMWARE_VERSION);
        id.protocol_major = PNEUMO_PROTOCOL_MAJOR;
        id.protocol_minor = PNEUMO_PROTOCOL_MINOR;
        id.device_kind = PNEUMO_KIND_ACTUATOR;
        id.firmware_major = (uint8_t)(firmware >> 16);
        id.firmware_minor = (uint8_t)(firmware >> 8);
        id.firmware_patch = (uint8_t)firmware;
        id.board_id = reg_raw(b, PN_ACT_I_BOARD_ID);
        id.capabilities = (uint16_t)reg_raw(b, PN_ACT_I_CAPABILITIES);
        return pn_encode_identify_reply(out, b->address, request->seq, &id);
    }
    default:
        return pn_encode_error_reply(out, b->address, request->seq, PNEUMO_ERR_UNKNOWN_MESSAGE,
                                     PNEUMO_NO_REGISTER, b->address);
    }
}

void pn_board_feed_watchdog(pn_board_t *b)
{
    b->wd_count = 0;
}

void pn_board_set_lateness(pn_board_t *b, uint32_t last_us, uint32_t max_us, uint8_t overrun)
{
    reg_set(b, PN_ACT_I_LAST_TICK_LATENESS_US, last_us);
    reg_set(b, PN_ACT_I_MAX_TICK_LATENESS_US, max_us);
    if (overrun) {
        b->faults |= PNEUMO_FAULT_OVERRUN;
    }
}

void pn_board_safe_shutdown(pn_board_t *b)
{
    go_idle(b);
}

void pn_board_observe(pn_board_t *b, int32_t encoder_counts, int16_t adc_count)
{
    b->position_counts = encoder_counts;
    b->force_count = adc_count;
    b->last_counts = encoder_counts;
    b->have_sample = 1;
}

/* ---- modes ------------------------------------------------------------------------------------------ */

static void trip(pn_board_t *b, uint8_t fault)
{
    b->faults |= fault;
    go_idle(b);
}

static int32_t target_counts(const pn_board_t *b)
{
    return clamp_i32(b->position_setpoint, b->soft_min, b->soft_max);
}

static void enter_mode(pn_board_t *b, int32_t counts, int16_t adc)
{
    int64_t u_num;
    int64_t u_den;
    uint8_t mode = b->mode;
    b->pending_entry = 0;
    b->soft_inside = 0;
    if (mode == POSITION) {
        unmap(b->duty, b->deadzone, b->knee_command, b->knee_pwm, &u_num, &u_den);
    } else {
        unmap(b->duty, b->deadzone, 0, 0, &u_num, &u_den);
    }
    b->sat_high = b->sat_low = 0;
    b->dither_residual = 0;
    if (mode == POSITION) {
        pfc_reset(&b->pos, counts, 100, u_num, u_den);
    } else if (mode == FORCE) {
        pfc_reset(&b->force, force_e4(adc), FORCE_DEN, u_num, u_den);
    } else if (mode == COMPLIANCE) {
        pfc_reset(&b->comp, force_e4(adc), FORCE_DEN, u_num, u_den);
        compliance_reset(&b->compliance, target_counts(b) - counts, adc);
    } else if (mode == EXCITATION) {
        if (reg_raw(b, PN_ACT_I_EXC_KIND) == PNEUMO_EXC_PRBS) {
            b->generator = 1;
            prbs_start(&b->prbs, (uint16_t)reg_raw(b, PN_ACT_I_PRBS_SEED), (uint8_t)reg_raw(b, PN_ACT_I_PRBS_BITS),
                       (uint16_t)reg_raw(b, PN_ACT_I_PRBS_HOLD), (int16_t)reg_raw(b, PN_ACT_I_PRBS_AMPLITUDE),
                       (int16_t)reg_int(b, PN_ACT_I_PRBS_OFFSET));
        } else {
            b->generator = 2;
            square_start(&b->square, (uint16_t)reg_raw(b, PN_ACT_I_SQUARE_PERIOD),
                         (int16_t)reg_raw(b, PN_ACT_I_SQUARE_AMPLITUDE), (int16_t)reg_int(b, PN_ACT_I_SQUARE_OFFSET),
                         (uint16_t)reg_raw(b, PN_ACT_I_SQUARE_HIGH_TICKS));
        }
    }
}

/* ---- the tick --------------------------------------------------------------------------------------- */

int16_t fw_tick(pn_board_t *b, int32_t counts, int16_t adc)
{
    uint8_t mode = b->mode;
    uint8_t sensor_bad;
    uint8_t saturated = 0;
    uint8_t at_soft_limit;
    uint8_t status = 0;
    int32_t duty = 0;
    int32_t setpoint_report = 0;

    b->position_counts = counts;
    b->force_count = adc;
    sensor_bad = (uint8_t)(b->have_sample && sensor_fault(counts, b->last_counts, adc));
    if (sensor_bad) {
        b->faults |= PNEUMO_FAULT_SENSOR;
    }
    if (mode != IDLE) {
        uint8_t fault = 0;
        if (watchdog_tick(b, 1)) fault |= PNEUMO_FAULT_WATCHDOG;
        if (force_limit_exceeded(adc, b->force_limit)) fault |= PNEUMO_FAULT_FORCE_LIMIT;
        if (sensor_bad) fault |= PNEUMO_FAULT_SENSOR;
        if (fault) {
            trip(b, fault);
            mode = IDLE;
        } else if (b->pending_entry) {
            enter_mode(b, counts, adc);
        }
    } else {
        (void)watchdog_tick(b, 0);
    }

    if (mode == POSITION || mode == FORCE || mode == COMPLIANCE) {
        pn_pfc_t *ctrl;
        pn_q_t reference;
        pn_q_t measured;
        pn_q_t command;
        int32_t limit;
        int32_t applied;
        if (mode == POSITION) {
            int32_t target = target_counts(b);
            ctrl = &b->pos;
            reference = pn_q_int(target);
            measured = pn_q_int(counts);
            setpoint_report = target;
            command = pfc_output(ctrl, reference, measured);
            limit = b->position_u_limit;
            if (b->deadband > 0u && target - counts <= (int32_t)b->deadband &&
                target - counts >= -(int32_t)b->deadband) {
                command = 0;
            }
        } else {
            measured = pn_q_int(force_e4(adc));
            if (mode == FORCE) {
                ctrl = &b->force;
                reference = pn_q_int((int32_t)b->force_setpoint * (FORCE_DEN / 100));
                setpoint_report = b->force_setpoint;
            } else {
                int64_t r7 = compliance_reference(&b->compliance, target_counts(b) - counts, b->sat_high,
                                                  b->sat_low);
                int64_t mag = r7 < 0 ? -r7 : r7;
                ctrl = &b->comp;
                reference = pn_q_ratio(r7, N7_PER_FORCE_E4);
                /* the report in 0.01 N, halves away from zero */
                setpoint_report = (int32_t)((mag + N7_PER_CENTINEWTON / 2) / N7_PER_CENTINEWTON);
                if (r7 < 0) {
                    setpoint_report = -setpoint_report;
                }
                b->compliance_r7 = r7;
            }
            command = pfc_output(ctrl, reference, measured);
            limit = b->u_limit;
        }
        b->sat_high = (uint8_t)(command >= pn_q_int(limit));
        b->sat_low = (uint8_t)(command <= -pn_q_int(limit));
        saturated = (uint8_t)(b->sat_high || b->sat_low);
        if (mode != POSITION && b->force_dither) {
            /* error-feedback rounding: the residual is carried to the next tick */
            pn_q_t clamped = command;
            (void)q_clamp_round(&clamped, limit);
            applied = clamp_i32(pn_q_round(pn_q_add(clamped, b->dither_residual)), -limit, limit);
            b->dither_residual = pn_q_add(b->dither_residual, pn_q_sub(clamped, pn_q_int(applied)));
        } else {
            applied = q_clamp_round(&command, limit);
        }
        pfc_update(ctrl, pn_q_int(applied), measured);
        duty = mode == POSITION ? knee_map(applied, b->deadzone, b->knee_command, b->knee_pwm)
                                : deadzone_map(applied, b->deadzone);
    } else if (mode == OPEN_LOOP || mode == EXCITATION) {
        int32_t raw;
        if (mode == OPEN_LOOP) {
            raw = b->pwm_open_loop;
        } else {
            raw = b->generator == 1u ? prbs_next(&b->prbs) : square_next(&b->square);
        }
        saturated = (uint8_t)(raw > b->pwm_limit || raw < -(int32_t)b->pwm_limit);
        duty = clamp_i32(raw, -(int32_t)b->pwm_limit, b->pwm_limit);
        setpoint_report = duty;
    }

    /* outward duty beyond a soft limit trips; position mode trips on leaving the soft stroke at all once
     * the rod has been inside since the mode started (safety.py soft_limit_left) */
    at_soft_limit = (uint8_t)(counts < b->soft_min || counts > b->soft_max);
    if (mode != IDLE && at_soft_limit &&
        ((mode == POSITION && b->soft_inside) || (counts < b->soft_min && duty < 0) ||
         (counts > b->soft_max && duty > 0))) {
        trip(b, PNEUMO_FAULT_SOFT_LIMIT);
        mode = IDLE;
        duty = 0;
        saturated = 0;
        setpoint_report = 0;
    }
    b->soft_inside = (uint8_t)(mode == POSITION && (b->soft_inside || !at_soft_limit));

    b->duty = (int16_t)duty;
    b->setpoint_report = clamp_i16(setpoint_report);
    b->last_counts = counts;
    b->have_sample = 1;
    b->stalled = stall_update(b, counts, duty);
    if (mode != IDLE) {
        status |= PNEUMO_STATUS_RUNNING;
        if (b->wd_timeout) {
            status |= PNEUMO_STATUS_WATCHDOG_ARMED;
        }
    }
    if (saturated) status |= PNEUMO_STATUS_PWM_SATURATED;
    if (at_soft_limit) status |= PNEUMO_STATUS_AT_SOFT_LIMIT;
    if (b->stalled) status |= PNEUMO_STATUS_STALLED;
    if (b->faults) status |= PNEUMO_STATUS_FAULT_ACTIVE;
    if (mode == COMPLIANCE && b->compliance.held) status |= PNEUMO_STATUS_INTEGRATOR_CLAMPED;
    b->status = status;
    b->tick_count++;
    return (int16_t)duty;
}

void pn_board_sample(const pn_board_t *b, pn_sample_t *out)
{
    out->board = b->address;
    out->position = clamp_i16(b->position_counts);
    out->force = b->force_count;
    out->pwm = b->duty;
    out->setpoint = b->setpoint_report;
    out->mode = b->mode;
    out->status = b->status;
    out->faults = b->faults;
}
