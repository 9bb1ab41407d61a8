/* pn_modes.c: mode changes and the control tick (emulator/firmware/modes.py; the order of pn_board.h). */
#include "pn_board_parts.h"

void pn_go_idle(pn_board_t *b)
{
    b->mode = IDLE;
    pn_act_set(b, PN_ACT_I_MODE, IDLE);
    b->pending_entry = 0;
    b->generator = 0;
    b->sat_high = b->sat_low = 0;
}

void pn_request_mode(pn_board_t *b, uint8_t mode)
{
    b->mode = mode;
    pn_act_set(b, PN_ACT_I_MODE, mode);
    if (mode == IDLE) {
        pn_go_idle(b);
    } else {
        b->pending_entry = 1;
    }
}

static void trip(pn_board_t *b, uint8_t fault)
{
    b->faults |= fault;
    pn_go_idle(b);
}

static int32_t target_counts(const pn_board_t *b)
{
    return pn_clamp_i32(b->position_setpoint, b->soft_min, b->soft_max);
}

static void enter_mode(pn_board_t *b, int32_t counts, int16_t adc)
{
    int64_t u_num;
    int64_t u_den;
    uint8_t mode = b->mode;
    b->pending_entry = 0;
    b->soft_inside = 0;
    if (mode == POSITION) {
        pn_unmap(b->duty, b->deadzone, b->knee_command, b->knee_pwm, &u_num, &u_den);
    } else {
        pn_unmap(b->duty, b->deadzone, 0, 0, &u_num, &u_den);
    }
    b->sat_high = b->sat_low = 0;
    b->dither_residual = 0;
    if (mode == POSITION) {
        pn_pfc_reset(pn_mode_controller(b, mode), counts, 100, u_num, u_den);
    } else if (mode == FORCE) {
        pn_pfc_reset(pn_mode_controller(b, mode), pn_force_e4(adc), FORCE_DEN, u_num, u_den);
    } else if (mode == COMPLIANCE) {
        pn_pfc_reset(pn_mode_controller(b, mode), pn_force_e4(adc), FORCE_DEN, u_num, u_den);
        pn_compliance_reset(&b->compliance, target_counts(b) - counts, adc);
    } else if (mode == EXCITATION) {
        if (pn_act_raw(b, PN_ACT_I_EXC_KIND) == PNEUMO_EXC_PRBS) {
            b->generator = 1;
            pn_prbs_start(&b->prbs, (uint16_t)pn_act_raw(b, PN_ACT_I_PRBS_SEED), (uint8_t)pn_act_raw(b, PN_ACT_I_PRBS_BITS),
                       (uint16_t)pn_act_raw(b, PN_ACT_I_PRBS_HOLD), (int16_t)pn_act_raw(b, PN_ACT_I_PRBS_AMPLITUDE),
                       (int16_t)pn_act_int(b, PN_ACT_I_PRBS_OFFSET));
        } else {
            b->generator = 2;
            pn_square_start(&b->square, (uint16_t)pn_act_raw(b, PN_ACT_I_SQUARE_PERIOD),
                         (int16_t)pn_act_raw(b, PN_ACT_I_SQUARE_AMPLITUDE), (int16_t)pn_act_int(b, PN_ACT_I_SQUARE_OFFSET),
                         (uint16_t)pn_act_raw(b, PN_ACT_I_SQUARE_HIGH_TICKS));
        }
    }
}

/* Step 1-3 of the tick: the sensors' plausibility, the safety trips of an active mode, a pending entry.
 * Returns the mode the law runs in (idle after a trip). */
static uint8_t tick_safety(pn_board_t *b, uint8_t mode, int32_t counts, int16_t adc)
{
    uint8_t sensor_bad = (uint8_t)(b->have_sample && pn_sensor_fault(counts, b->last_counts, adc));
    if (sensor_bad) {
        b->faults |= PNEUMO_FAULT_SENSOR;
    }
    if (mode == IDLE) {
        (void)pn_watchdog_tick(b, 0);
        return IDLE;
    }
    {
        uint8_t fault = 0;
        if (pn_watchdog_tick(b, 1)) fault |= PNEUMO_FAULT_WATCHDOG;
        if (pn_force_limit_exceeded(adc, b->force_limit)) fault |= PNEUMO_FAULT_FORCE_LIMIT;
        if (sensor_bad) fault |= PNEUMO_FAULT_SENSOR;
        if (fault) {
            trip(b, fault);
            return IDLE;
        }
    }
    if (b->pending_entry) {
        enter_mode(b, counts, adc);
    }
    return mode;
}

/* What the law of a tick reports: the setpoint in the telemetry, and whether it saturated (STATUS). */
typedef struct {
    int32_t setpoint_report;
    uint8_t saturated;
} pn_tick_out_t;

/* The closed-loop modes' PFC-O: the controller of the mode, its measured output (counts or 10^-4 N), the
 * command's limit, and the command before clamping (a position command inside the dead band is 0). */
static pn_pfc_t *loop_command(pn_board_t *b, uint8_t mode, int32_t counts, int16_t adc, pn_q_t *measured,
                              int32_t *limit, pn_q_t *command, pn_tick_out_t *out)
{
    pn_pfc_t *ctrl = pn_mode_controller(b, mode);
    pn_q_t reference;
    if (mode == POSITION) {
        int32_t target = target_counts(b);
        *measured = pn_q_int(counts);
        *limit = b->position_u_limit;
        out->setpoint_report = target;
        *command = pn_pfc_output(ctrl, pn_q_int(target), *measured);
        if (b->deadband > 0u && target - counts <= (int32_t)b->deadband && target - counts >= -(int32_t)b->deadband) {
            *command = 0;
        }
        return ctrl;
    }
    *measured = pn_q_int(pn_force_e4(adc));
    *limit = b->u_limit;
    if (mode == FORCE) {
        reference = pn_q_int((int32_t)b->force_setpoint * (FORCE_DEN / 100));
        out->setpoint_report = b->force_setpoint;
    } else {
        int64_t r7 = pn_compliance_reference(&b->compliance, target_counts(b) - counts, b->sat_high, b->sat_low);
        int64_t mag = r7 < 0 ? -r7 : r7;
        reference = pn_q_ratio(r7, N7_PER_FORCE_E4);
        /* the report in 0.01 N, halves away from zero */
        out->setpoint_report = (int32_t)((mag + N7_PER_CENTINEWTON / 2) / N7_PER_CENTINEWTON);
        if (r7 < 0) {
            out->setpoint_report = -out->setpoint_report;
        }
        b->compliance_r7 = (int32_t)r7; /* within +-r_limit */
    }
    *command = pn_pfc_output(ctrl, reference, *measured);
    return ctrl;
}

/* Step 4 for position, force and compliance: the command clamped, rounded (the force loops' dither carries
 * the rounding residual to the next tick), fed to the observer, mapped through the compensation. */
static int32_t closed_loop_duty(pn_board_t *b, uint8_t mode, int32_t counts, int16_t adc, pn_tick_out_t *out)
{
    pn_q_t measured;
    pn_q_t command;
    int32_t limit;
    int32_t applied;
    pn_pfc_t *ctrl = loop_command(b, mode, counts, adc, &measured, &limit, &command, out);
    b->sat_high = (uint8_t)(command >= pn_q_int(limit));
    b->sat_low = (uint8_t)(command <= -pn_q_int(limit));
    out->saturated = (uint8_t)(b->sat_high || b->sat_low);
    if (mode != POSITION && b->force_dither) {
        pn_q_t clamped = command;
        (void)pn_q_clamp_round(&clamped, limit);
        applied = pn_clamp_i32(pn_q_round(pn_q_add(clamped, b->dither_residual)), -limit, limit);
        b->dither_residual = pn_q_add(b->dither_residual, pn_q_sub(clamped, pn_q_int(applied)));
    } else {
        applied = pn_q_clamp_round(&command, limit);
    }
    pn_pfc_update(ctrl, pn_q_int(applied), measured);
    return mode == POSITION ? pn_knee_map(applied, b->deadzone, b->knee_command, b->knee_pwm)
                            : pn_deadzone_map(applied, b->deadzone);
}

/* Step 4 for open loop and excitation: PWM_OPEN_LOOP or the generator, clamped to PWM_LIMIT. */
static int32_t open_loop_duty(pn_board_t *b, uint8_t mode, pn_tick_out_t *out)
{
    int32_t raw;
    int32_t duty;
    if (mode == OPEN_LOOP) {
        raw = b->pwm_open_loop;
    } else {
        raw = b->generator == 1u ? pn_prbs_next(&b->prbs) : pn_square_next(&b->square);
    }
    out->saturated = (uint8_t)(raw > b->pwm_limit || raw < -(int32_t)b->pwm_limit);
    duty = pn_clamp_i32(raw, -(int32_t)b->pwm_limit, b->pwm_limit);
    out->setpoint_report = duty;
    return duty;
}

/* Step 6: the STATUS bits of this tick. */
static uint8_t status_bits(const pn_board_t *b, uint8_t mode, uint8_t saturated, uint8_t at_soft_limit)
{
    uint8_t status = 0;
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
    return status;
}

int16_t fw_tick(pn_board_t *b, int32_t counts, int16_t adc)
{
    uint8_t mode;
    uint8_t at_soft_limit;
    int32_t duty = 0;
    pn_tick_out_t out = {0, 0};

    b->position_counts = counts;
    b->force_count = adc;
    mode = tick_safety(b, b->mode, counts, adc);
    if (mode == POSITION || mode == FORCE || mode == COMPLIANCE) {
        duty = closed_loop_duty(b, mode, counts, adc, &out);
    } else if (mode == OPEN_LOOP || mode == EXCITATION) {
        duty = open_loop_duty(b, mode, &out);
    }

    /* step 5: outward duty beyond a soft limit trips; position mode trips on leaving the soft stroke at
     * all once the rod has been inside since the mode started (safety.py soft_limit_left) */
    at_soft_limit = (uint8_t)(counts < b->soft_min || counts > b->soft_max);
    if (mode != IDLE && at_soft_limit &&
        ((mode == POSITION && b->soft_inside) || (counts < b->soft_min && duty < 0) ||
         (counts > b->soft_max && duty > 0))) {
        trip(b, PNEUMO_FAULT_SOFT_LIMIT);
        mode = IDLE;
        duty = 0;
        out.saturated = 0;
        out.setpoint_report = 0;
    }
    b->soft_inside = (uint8_t)(mode == POSITION && (b->soft_inside || !at_soft_limit));

    b->duty = (int16_t)duty;
    b->setpoint_report = pn_clamp_i16(out.setpoint_report);
    b->last_counts = counts;
    b->have_sample = 1;
    b->stalled = pn_stall_update(b, counts, duty);
    b->status = status_bits(b, mode, out.saturated, at_soft_limit);
    b->tick_count++;
    return (int16_t)duty;
}
