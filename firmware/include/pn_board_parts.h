/* pn_board_parts.h: the parts of one actuator board (pn_board.h), one source file per module of the Python
 * firmware (emulator/firmware/): registers and host requests in pn_board.c (board.py), pn_rules.c
 * (rules.py), pn_settings.c (settings.py: the registers decoded at write time), pn_modes.c (modes.py and
 * the tick), pn_pfc.c, pn_compliance.c, pn_actuation.c, pn_excitation.c and pn_safety.c. What they share
 * lives here; a target uses pn_board.h only. */
#ifndef PN_BOARD_PARTS_H
#define PN_BOARD_PARTS_H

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

/* The integer units of the law (generated from protocol/firmware.py, checked there to be exact). */
#define N7_PER_KS_COUNT PN_FW_N7_PER_KS_ERROR
#define N7_PER_KI_COUNT PN_FW_N7_PER_KI_ERROR
#define N7_PER_FORCE_E4 PN_FW_N7_PER_FORCE_E4
#define N7_PER_CENTINEWTON PN_FW_N7_PER_FORCE_UNIT
/* the compliance law's bounds, its integrator and its reference are kept in 32 bits (pn_compliance_t) */
PN_STATIC_ASSERT((int64_t)PNEUMO_ACT_COMPLIANCE_I_LIMIT_MAX * N7_PER_CENTINEWTON <= INT32_MAX &&
                     (int64_t)PNEUMO_ACT_FORCE_LIMIT_MAX * N7_PER_CENTINEWTON <= INT32_MAX &&
                     (int64_t)PNEUMO_ACT_FORCE_SETPOINT_MAX * N7_PER_CENTINEWTON <= INT32_MAX,
                 compliance_bounds_fit_32_bits);

/* ---- registers (pn_board.c) ------------------------------------------------------------------------- */

extern const pn_reg_table_t pn_act_table;
uint32_t pn_act_raw(const pn_board_t *b, uint8_t index);
int32_t pn_act_int(const pn_board_t *b, uint8_t index);
void pn_act_set(pn_board_t *b, uint8_t index, uint32_t raw);
int32_t pn_clamp_i32(int32_t v, int32_t low, int32_t high);
int16_t pn_clamp_i16(int32_t v);

/* ---- settings.py (pn_settings.c): decoded on each accepted write, never per tick --------------------- */

void pn_decode_settings(pn_board_t *b);
/* The gain banks of the mask (1 position, 2 force, 4 compliance) were stored, or CONTROL_LAW: the decoded
 * controller is dropped when its bank or its law changed. */
void pn_banks_changed(pn_board_t *b, uint8_t touched);
/* The controller of a closed-loop mode, its bank decoded first unless it already is (its states are the
 * mode's only while the mode runs: every entry resets them). */
pn_pfc_t *pn_mode_controller(pn_board_t *b, uint8_t mode);

/* ---- modes.py (pn_modes.c) -------------------------------------------------------------------------- */

void pn_go_idle(pn_board_t *b);
void pn_request_mode(pn_board_t *b, uint8_t mode);

/* ---- actuation.py (pn_actuation.c): dead zone, knee, limits ----------------------------------------- */

int32_t pn_deadzone_map(int32_t u, int32_t dz);
int32_t pn_knee_map(int32_t u, int32_t dz, int32_t uk, int32_t pk);
void pn_unmap(int32_t duty, int32_t dz, int32_t uk, int32_t pk, int64_t *num, int64_t *den);
int32_t pn_command_limit(int32_t pwm_limit, int32_t dz, int32_t uk, int32_t pk);
uint8_t pn_knee_valid(int32_t dz, int32_t uk, int32_t pk);
/* The command clamped to +-limit in place, and rounded to a whole count. */
int32_t pn_q_clamp_round(pn_q_t *command, int32_t limit);

/* ---- pfc.py (pn_pfc.c) ------------------------------------------------------------------------------ */

void pn_pfc_reset(pn_pfc_t *c, int64_t y_num, int64_t y_den, int64_t u_num, int64_t u_den);
pn_q_t pn_pfc_output(const pn_pfc_t *c, pn_q_t r, pn_q_t y);
void pn_pfc_update(pn_pfc_t *c, pn_q_t u, pn_q_t y);

/* ---- compliance.py (pn_compliance.c) ---------------------------------------------------------------- */

void pn_compliance_reset(pn_compliance_t *c, int32_t error_counts, int16_t adc);
int64_t pn_compliance_reference(pn_compliance_t *c, int32_t error_counts, uint8_t pwm_high, uint8_t pwm_low);

/* ---- excitation.py (pn_excitation.c) ---------------------------------------------------------------- */

uint8_t pn_prbs_seed_valid(uint32_t seed, uint32_t bits);
void pn_prbs_start(pn_prbs_t *g, uint16_t seed, uint8_t bits, uint16_t hold, int16_t amplitude, int16_t offset);
int16_t pn_prbs_next(pn_prbs_t *g);
void pn_square_start(pn_square_t *g, uint16_t period, int16_t amplitude, int16_t offset, uint16_t high);
int16_t pn_square_next(pn_square_t *g);
uint8_t pn_square_valid(uint32_t period, uint32_t high);

/* ---- safety.py (pn_safety.c) ------------------------------------------------------------------------ */

uint16_t pn_watchdog_ticks(uint16_t ms);
uint8_t pn_watchdog_tick(pn_board_t *b, uint8_t armed);
/* force in units of 10^-4 N (eq 40, exact) */
int32_t pn_force_e4(int16_t adc);
uint8_t pn_force_limit_exceeded(int16_t adc, uint16_t limit);
uint8_t pn_sensor_fault(int32_t counts, int32_t previous, int16_t adc);
uint8_t pn_stall_update(pn_board_t *b, int32_t counts, int32_t duty);

#endif /* PN_BOARD_PARTS_H */
