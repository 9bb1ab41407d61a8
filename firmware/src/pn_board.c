/* pn_board.c: the actuator board (pn_board.h) - its register file, construction, host requests and
 * telemetry sample (emulator/firmware/board.py and registers.py). The laws, rules and the tick are in the
 * files pn_board_parts.h lists. */
#include "pn_board_parts.h"

/* ---- register storage ------------------------------------------------------------------------------- */

const pn_reg_table_t pn_act_table = {pn_act_regs, PN_ACT_REG_COUNT};

uint32_t pn_act_raw(const pn_board_t *b, uint8_t index)
{
    pn_reg_t entry;
    pn_reg_entry(&pn_act_table, index, &entry);
    return pn_store_get(b->storage, &entry);
}

int32_t pn_act_int(const pn_board_t *b, uint8_t index)
{
    uint32_t raw = pn_act_raw(b, index);
    return (raw & 0x80000000u) ? -(int32_t)(~raw) - 1 : (int32_t)raw;
}

void pn_act_set(pn_board_t *b, uint8_t index, uint32_t raw)
{
    pn_reg_t entry;
    pn_reg_entry(&pn_act_table, index, &entry);
    pn_store_set(b->storage, &entry, raw);
}

int32_t pn_clamp_i32(int32_t v, int32_t low, int32_t high)
{
    return v < low ? low : v > high ? high : v;
}

int16_t pn_clamp_i16(int32_t v)
{
    return (int16_t)pn_clamp_i32(v, -32768L, 32767L);
}

/* ---- construction ----------------------------------------------------------------------------------- */

void pn_board_init(pn_board_t *b, uint8_t address, const pn_board_identity_t *identity)
{
    uint8_t *p = (uint8_t *)b;
    size_t i;
    for (i = 0; i < sizeof *b; i++) {
        p[i] = 0;
    }
    pn_store_defaults(b->storage, &pn_act_table);
    b->address = address;
    pn_act_set(b, PN_ACT_I_PROTOCOL_VERSION, ((uint32_t)PNEUMO_PROTOCOL_MAJOR << 8) | PNEUMO_PROTOCOL_MINOR);
    pn_act_set(b, PN_ACT_I_FIRMWARE_VERSION, ((uint32_t)identity->firmware_major << 16) |
                                               ((uint32_t)identity->firmware_minor << 8) |
                                               identity->firmware_patch);
    pn_act_set(b, PN_ACT_I_BOARD_ID, identity->board_id);
    pn_act_set(b, PN_ACT_I_CAPABILITIES, identity->capabilities);
    pn_act_set(b, PN_ACT_I_FIRMWARE_TARGET, identity->target);
    pn_act_set(b, PN_ACT_I_FIRMWARE_BUILD, identity->build);
    pn_act_set(b, PN_ACT_I_MODE, IDLE);
    b->mode = IDLE;
    b->generator = 0;
    pn_decode_settings(b);
    b->ctrl_bank = 0; /* no bank decoded: the first closed-loop tick decodes its own */
}

void pn_board_reset(pn_board_t *b, const pn_board_identity_t *identity)
{
    /* a power cycle of the board alone: what the device clock owns (the tick count and the lateness
     * registers) runs on with the bus's time, everything else returns to pn_board_init's state */
    uint32_t tick = b->tick_count;
    uint32_t last_us = pn_act_raw(b, PN_ACT_I_LAST_TICK_LATENESS_US);
    uint32_t max_us = pn_act_raw(b, PN_ACT_I_MAX_TICK_LATENESS_US);
    pn_board_init(b, b->address, identity);
    b->tick_count = tick;
    pn_act_set(b, PN_ACT_I_TICK, tick);
    pn_act_set(b, PN_ACT_I_LAST_TICK_LATENESS_US, last_us);
    pn_act_set(b, PN_ACT_I_MAX_TICK_LATENESS_US, max_us);
}

uint8_t pn_board_set_default(pn_board_t *b, uint8_t reg, uint32_t raw)
{
    int16_t index = pn_reg_find(&pn_act_table, reg);
    pn_reg_t entry;
    if (index < 0) {
        return 0;
    }
    pn_reg_entry(&pn_act_table, (uint8_t)index, &entry);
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
    pn_decode_settings(b);
    pn_banks_changed(b, banks);
}

/* ---- host requests ---------------------------------------------------------------------------------- */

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
        pn_act_set(b, (uint8_t)pn_reg_find(&pn_act_table, address), pairs[i].raw);
        if (address >= PN_ACT_POSITION_A1 && address <= PN_ACT_POSITION_N) touched |= 1u;
        if (address >= PN_ACT_FORCE_A1 && address <= PN_ACT_FORCE_N) touched |= 2u;
        if (address >= PN_ACT_COMPLIANCE_A1 && address <= PN_ACT_COMPLIANCE_N) touched |= 4u;
        law_written |= (uint8_t)(address == PN_ACT_CONTROL_LAW);
        watchdog_written |= (uint8_t)(address == PN_ACT_WATCHDOG_MS);
    }
    pn_decode_settings(b);
    if (touched || law_written) {
        pn_banks_changed(b, touched);
    }
    if (watchdog_written) {
        b->wd_count = 0;
    }
    if (mode_requested && mode != b->mode) {
        pn_request_mode(b, mode);
    }
    return 0;
}

uint8_t pn_board_check_read(const pn_board_t *b, const uint8_t *regs, uint8_t n, uint8_t *reg)
{
    uint8_t i;
    (void)b;
    for (i = 0; i < n; i++) {
        int16_t index = pn_reg_find(&pn_act_table, regs[i]);
        pn_reg_t entry;
        *reg = regs[i];
        if (index < 0) {
            return PNEUMO_ERR_UNKNOWN_REGISTER;
        }
        pn_reg_entry(&pn_act_table, (uint8_t)index, &entry);
        if (!(entry.flags & PN_REG_READABLE)) {
            return PNEUMO_ERR_WRITE_ONLY;
        }
    }
    *reg = PNEUMO_NO_REGISTER;
    return 0;
}

static void refresh_live(pn_board_t *b)
{
    uint8_t status = (uint8_t)(b->status & ~PNEUMO_STATUS_FAULT_ACTIVE);
    pn_act_set(b, PN_ACT_I_TICK, b->tick_count);
    pn_act_set(b, PN_ACT_I_STATUS, b->faults ? (uint8_t)(status | PNEUMO_STATUS_FAULT_ACTIVE) : status);
    pn_act_set(b, PN_ACT_I_FAULTS, b->faults);
    pn_act_set(b, PN_ACT_I_POSITION, (uint32_t)(int32_t)pn_clamp_i16(b->position_counts));
    pn_act_set(b, PN_ACT_I_FORCE_ADC, (uint32_t)(int32_t)b->force_count);
    pn_act_set(b, PN_ACT_I_PWM_APPLIED, (uint32_t)(int32_t)b->duty);
    pn_act_set(b, PN_ACT_I_MODE, b->mode);
}

uint32_t pn_board_read(pn_board_t *b, uint8_t reg)
{
    int16_t index = pn_reg_find(&pn_act_table, reg);
    if (index < 0) {
        return 0;
    }
    refresh_live(b);
    return pn_act_raw(b, (uint8_t)index);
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
            pairs[i].raw = pn_act_raw(b, (uint8_t)pn_reg_find(&pn_act_table, regs[i]));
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
        uint32_t firmware = pn_act_raw(b, PN_ACT_I_FIRMWARE_VERSION);
        id.protocol_major = PNEUMO_PROTOCOL_MAJOR;
        id.protocol_minor = PNEUMO_PROTOCOL_MINOR;
        id.device_kind = PNEUMO_KIND_ACTUATOR;
        id.firmware_major = (uint8_t)(firmware >> 16);
        id.firmware_minor = (uint8_t)(firmware >> 8);
        id.firmware_patch = (uint8_t)firmware;
        id.board_id = pn_act_raw(b, PN_ACT_I_BOARD_ID);
        id.capabilities = (uint16_t)pn_act_raw(b, PN_ACT_I_CAPABILITIES);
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
    pn_act_set(b, PN_ACT_I_LAST_TICK_LATENESS_US, last_us);
    pn_act_set(b, PN_ACT_I_MAX_TICK_LATENESS_US, max_us);
    if (overrun) {
        b->faults |= PNEUMO_FAULT_OVERRUN;
    }
}

void pn_board_safe_shutdown(pn_board_t *b)
{
    pn_go_idle(b);
}

void pn_board_observe(pn_board_t *b, int32_t encoder_counts, int16_t adc_count)
{
    b->position_counts = encoder_counts;
    b->force_count = adc_count;
    b->last_counts = encoder_counts;
    b->have_sample = 1;
}

void pn_board_sample(const pn_board_t *b, pn_sample_t *out)
{
    out->board = b->address;
    out->position = pn_clamp_i16(b->position_counts);
    out->force = b->force_count;
    out->pwm = b->duty;
    out->setpoint = b->setpoint_report;
    out->mode = b->mode;
    out->status = b->status;
    out->faults = b->faults;
}
