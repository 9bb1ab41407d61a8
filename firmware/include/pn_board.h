/* pn_board.h: one actuator board - register file, write rules, modes, safety and the control tick.
 *
 * The same behaviour as the Python firmware (emulator/firmware/board.py), in integer arithmetic:
 *
 * One tick (fw_tick), in order:
 * 1. Sensors: encoder counts and the force ADC count n_p (force = 104.9074 - 0.8437 n_p N, eq 40).
 * 2. Safety while a mode is active: host watchdog, force limit, sensor plausibility; a trip latches its
 *    FAULTS bit and forces idle at once.
 * 3. A pending mode change takes effect, bumplessly on the fresh sample.
 * 4. The mode's law: idle 0; open loop PWM_OPEN_LOOP; excitation the generator; position / force PFC-O;
 *    compliance eq (41)-(42) then the force PFC-O on the COMPLIANCE bank. Closed-loop commands are
 *    clamped to the command limit, rounded (or dithered), fed to the observer/model, mapped through the
 *    dead-zone (position: knee) compensation and rounded again.
 * 5. Soft stroke limits: a duty driving further out beyond [SOFT_MIN, SOFT_MAX] latches SOFT_LIMIT; in
 *    position mode leaving the soft stroke latches it whatever the duty, once the rod has been inside.
 * 6. Status bits. The duty is returned (-255..255): the caller sends it to the valves.
 *
 * Writes are atomic: every pair is checked (table: access, range, repeats, idle-only; board rules: soft
 * limits, square wave, knee, faults, PRBS seed) before anything is stored. Settings are decoded from the
 * registers on each accepted write, never per tick, except the gain banks: only the bank of the mode that
 * runs is decoded, into the one controller, by the tick that first needs it (a closed-loop mode's entry,
 * or its first tick after the bank or CONTROL_LAW changed). A write of CONTROL_LAW thus decodes nothing
 * (every bank again would outlast a control period on an ATmega328P: docs/firmware.md, "Target builds
 * and budgets"), and the law takes effect at that tick as it would have anyway: the decoded gains are read
 * by the tick alone. NV_COMMAND leaves a request for the target to carry out on its non-volatile memory
 * (pn_nvstore.h). */
#ifndef PN_BOARD_H
#define PN_BOARD_H

#include "pn_codec.h"
#include "pn_fixed.h"
#include "pn_regs.h"

#define PN_PWM_MAX PNEUMO_ACT_PWM_LIMIT_MAX /* full duty */

/* One PFC-O controller on one gain bank (pfc.py): the gains as fixed-point, the three states in Q32. */
typedef struct {
    pn_q_t x[3];
    pn_gain_t f[3];   /* -a1, -a2, -a3: first row of the companion matrix */
    pn_gain_t b[3];   /* the C row */
    pn_gain_t kc[3];
    pn_gain_t pc;
    pn_gain_t k[3];   /* observer column */
    pn_gain_t g[3];   /* Kc - Pc C, the offset-free law's state gain */
    int64_t b_sum;    /* 10^9 B(1) */
    int32_t a_sum;    /* 10^7 A(1) */
    uint8_t offset_free;
} pn_pfc_t;

/* Eq (41)-(42) with anti-windup (compliance.py), exactly, in integers of 10^-7 N: with the register scales
 * (ks 0.001 N/mm, kI 0.001 N/(mm s), Ts 0.01 s, 0.01 mm counts, eq (40) to 10^-4 N) every term of the law
 * is a whole number of 10^-7 N, so nothing is rounded until the force reference meets the PFC. The terms
 * are formed in 64 bits; what is kept fits 32: the bounds (at most 150 N, 1.5 x 10^9), the integrator and
 * the reference, clamped to them (pn_board_parts.h checks it). */
typedef struct {
    int32_t integral; /* 10^-7 N, |integral| <= a bound the limit had */
    int32_t i_limit;
    int32_t r_limit;
    int32_t ks;       /* raw KS: 100 x 10^-7 N per count of error */
    int32_t ki;       /* raw KI: 10^-7 N per count of error per tick */
    uint8_t held;
} pn_compliance_t;

typedef struct {
    uint16_t state;
    uint16_t feedback;
    uint16_t hold;
    uint16_t remaining;
    int16_t high;
    int16_t low;
    int16_t level;
    uint8_t top;
} pn_prbs_t;

typedef struct {
    uint16_t period;
    uint16_t high_ticks;
    uint16_t phase;
    int16_t high;
    int16_t low;
} pn_square_t;

/* The identity a board announces (IdentifyReply and the identity registers), and which build answers
 * (FIRMWARE_TARGET, FIRMWARE_BUILD: PNEUMO_TARGET_*, the build's hash; 0 = not stated). */
typedef struct {
    uint32_t board_id;
    uint16_t capabilities;
    uint8_t firmware_major;
    uint8_t firmware_minor;
    uint8_t firmware_patch;
    uint8_t target;
    uint32_t build;
} pn_board_identity_t;

typedef struct {
    pn_pfc_t ctrl;            /* the PFC-O of the closed-loop mode that runs, on its bank */
    pn_compliance_t compliance;
    int32_t compliance_r7;    /* the last force reference of compliance mode, 10^-7 N (|r| <= r_limit) */
    pn_q_t dither_residual;
    pn_prbs_t prbs;
    pn_square_t square;
    uint32_t tick_count;
    int32_t position_counts;
    int32_t last_counts;
    int32_t stall_last;
    int32_t u_limit;          /* command limit, whole PWM counts */
    int32_t position_u_limit; /* position mode (knee) command limit */
    uint16_t wd_timeout;      /* ticks, 0 = off */
    uint16_t wd_count;
    uint16_t deadband;        /* counts */
    uint16_t force_limit;     /* 0.01 N, 0 = off */
    int16_t force_count;
    int16_t duty;             /* the duty sent last tick (PWM_APPLIED) */
    int16_t setpoint_report;
    int16_t pwm_open_loop;
    int16_t soft_min;
    int16_t soft_max;
    int16_t position_setpoint;
    int16_t force_setpoint;   /* 0.01 N */
    uint8_t storage[PN_ACT_STORAGE_SIZE];
    uint8_t address;
    uint8_t mode;
    uint8_t faults;
    uint8_t status;
    uint8_t pwm_limit;
    uint8_t deadzone;
    uint8_t knee_command;
    uint8_t knee_pwm;
    uint8_t force_dither;
    uint8_t generator;        /* 0 none, 1 PRBS, 2 square */
    uint8_t have_sample;
    uint8_t pending_entry;
    uint8_t sat_high;
    uint8_t sat_low;
    uint8_t stall_count;
    uint8_t stalled;
    uint8_t soft_inside;      /* position mode, and the rod inside the soft stroke since its entry */
    uint8_t nv_request;       /* NV_COMMAND not yet carried out by the target (pn_nvstore.h) */
    uint8_t ctrl_bank;        /* the bank decoded into ctrl (1 position, 2 force, 4 compliance), 0: none */
} pn_board_t;

/* A board at I2C `address` with every register at its default. */
void pn_board_init(pn_board_t *b, uint8_t address, const pn_board_identity_t *identity);
/* Back to pn_board_init's state (the build's defaults are set again by the caller), keeping the tick count
 * and the tick lateness registers, which the device clock owns: the fixture's RESET. */
void pn_board_reset(pn_board_t *b, const pn_board_identity_t *identity);
/* Set a register's raw value before the board runs (a build's own defaults, e.g. PWM_DEADZONE): range
 * checked against the table (0 if refused), access ignored. A reset returns the registers to the table's
 * defaults: the caller sets the build's again, then loads the non-volatile store (pn_nvstore.h). */
uint8_t pn_board_set_default(pn_board_t *b, uint8_t reg, uint32_t raw);
/* Decode the settings again after the core changed registers itself (a store loaded): all, or the
 * settings and the gain banks of the mask (1 position, 2 force, 4 compliance; a change of the law counts
 * for every bank). A bank is decoded by the next tick that runs its mode. */
void pn_board_reload(pn_board_t *b);
void pn_board_reload_banks(pn_board_t *b, uint8_t banks);

/* The ErrorReply code a host write of these pairs would get (0: accepted) and the register it names;
 * changes nothing. */
uint8_t pn_board_check_write(const pn_board_t *b, const pn_regval_t *pairs, uint8_t n, uint8_t *reg);
/* Check, then apply all pairs, or none (returns the refusal code as pn_board_check_write). */
uint8_t pn_board_write(pn_board_t *b, const pn_regval_t *pairs, uint8_t n, uint8_t *reg);
/* The ErrorReply code of a read of these registers (0: readable) and the register it names. */
uint8_t pn_board_check_read(const pn_board_t *b, const uint8_t *regs, uint8_t n, uint8_t *reg);
/* The raw value a host read of `reg` returns now (the live registers refreshed). */
uint32_t pn_board_read(pn_board_t *b, uint8_t reg);

/* Answer one host request addressed to this board into `out` (a wire frame); returns its length. */
uint8_t pn_board_handle(pn_board_t *b, const pn_frame_t *request, uint8_t *out);

/* A valid host frame for this board arrived: the watchdog starts over. */
void pn_board_feed_watchdog(pn_board_t *b);
/* The clock's lateness of the last tick and its maximum (us); overrun latches the OVERRUN warning. */
void pn_board_set_lateness(pn_board_t *b, uint32_t last_us, uint32_t max_us, uint8_t overrun);
/* Force idle now (valves closed from the next tick); no fault is latched. */
void pn_board_safe_shutdown(pn_board_t *b);
/* Read the sensors into the live registers without running the law (once at power-up). */
void pn_board_observe(pn_board_t *b, int32_t encoder_counts, int16_t adc_count);
/* One control period: sensors in, the duty for the valves out (-255..255). */
int16_t fw_tick(pn_board_t *b, int32_t encoder_counts, int16_t adc_count);
/* This board's telemetry sample of the last tick. */
void pn_board_sample(const pn_board_t *b, pn_sample_t *out);

/* ---- the I2C slave side (pn_board_i2c.c; the transactions of protocol/i2c.py) ------------------------ */

/* Room an answer needs: the length byte, and a reply built as a wire frame before it is unframed. */
#define PN_I2C_ANSWER_BUFFER (1 + PNEUMO_MAX_WIRE_FRAME)

/* Answer one transaction the bridge addressed to this board: `tx` is what the master wrote (command and
 * data), `rx` (PN_I2C_ANSWER_BUFFER bytes) receives the answer [length][data]; `rx` may be tx - 1 (one
 * buffer for both): every byte of tx is read before the first byte of rx is written. Returns the answer's size,
 * 0 for a command without one (FEED, the bus scan's empty write). A malformed transaction, or a FORWARDed
 * body that fails its CRC, is answered with length 0 and changes nothing. */
uint8_t pn_board_i2c_transfer(pn_board_t *b, const uint8_t *tx, uint8_t tx_len, uint8_t *rx);
/* Take one general call. Returns 1 when it asks for a control period now (TICK): the caller runs
 * pn_actuator_period (or fw_tick) before the next transaction. */
uint8_t pn_board_i2c_general_call(pn_board_t *b, const uint8_t *data, uint8_t len);

#endif /* PN_BOARD_H */
