/* pn_bridge.c: the bridge board (see pn_bridge.h); function by function the Python emulator/bus/bridge.py.
 * In app/: it runs on a HAL (the UART and the I2C master), linked where one exists. */
#include "pn_bridge.h"

static const pn_reg_table_t brg_table = {pn_brg_regs, PN_BRG_REG_COUNT};

PN_STATIC_ASSERT(PN_BRIDGE_MAX_BOARDS <= PNEUMO_ACTUATOR_ADDRESS_MAX - PNEUMO_ACTUATOR_ADDRESS_MIN + 1, boards);
PN_STATIC_ASSERT(PNEUMO_SYNC_QUEUE_DEPTH <= 255, queue_length_in_a_byte);

/* ---- registers -------------------------------------------------------------------------------------- */

static void reg_set_index(pn_bridge_t *b, uint8_t index, uint32_t raw)
{
    pn_reg_t entry;
    pn_reg_entry(&brg_table, index, &entry);
    pn_store_set(b->storage, &entry, raw);
}

static uint32_t reg_get_index(const pn_bridge_t *b, uint8_t index)
{
    pn_reg_t entry;
    pn_reg_entry(&brg_table, index, &entry);
    return pn_store_get(b->storage, &entry);
}

static void refresh(pn_bridge_t *b)
{
    reg_set_index(b, PN_BRG_I_TICK, b->tick);
    reg_set_index(b, PN_BRG_I_FRAMES_IN, b->frames_in);
    reg_set_index(b, PN_BRG_I_FRAMES_OUT, b->frames_out);
    reg_set_index(b, PN_BRG_I_CRC_ERRORS, b->decoder.stats.crc_errors);
    reg_set_index(b, PN_BRG_I_FRAMING_ERRORS, b->decoder.stats.framing_errors);
    reg_set_index(b, PN_BRG_I_TELEMETRY_DROPPED, b->telemetry_dropped);
    reg_set_index(b, PN_BRG_I_SYNC_FAILED, b->sync_failed);
    reg_set_index(b, PN_BRG_I_WRITES_SERVED, b->writes_served);
    reg_set_index(b, PN_BRG_I_RETRIES_ANSWERED, b->retries_answered);
    reg_set_index(b, PN_BRG_I_CREDIT_REMAINING, b->credit);
}

uint32_t pn_bridge_read(pn_bridge_t *b, uint8_t reg)
{
    int16_t index = pn_reg_find(&brg_table, reg);
    if (index < 0) {
        return 0;
    }
    refresh(b);
    return reg_get_index(b, (uint8_t)index);
}

uint8_t pn_bridge_set(pn_bridge_t *b, uint8_t reg, uint32_t raw)
{
    int16_t index = pn_reg_find(&brg_table, reg);
    pn_reg_t entry;
    if (index < 0) {
        return 0;
    }
    pn_reg_entry(&brg_table, (uint8_t)index, &entry);
    if (!pn_reg_in_range(&entry, raw)) {
        return 0;
    }
    pn_store_set(b->storage, &entry, raw);
    return 1;
}

/* ---- the bus ---------------------------------------------------------------------------------------- */

static uint8_t is_board(const pn_bridge_t *b, uint8_t address)
{
    uint8_t i;
    for (i = 0; i < b->board_count; i++) {
        if (b->boards[i] == address) {
            return 1;
        }
    }
    return 0;
}

static uint8_t is_device(const pn_bridge_t *b, uint8_t address)
{
    return (uint8_t)(is_board(b, address) || (b->fixture && address == PNEUMO_FIXTURE_ADDRESS));
}

static uint8_t general_call(pn_bridge_t *b, pn_hal_t *hal, uint8_t len)
{
    return hal_i2c_transfer(hal, PNEUMO_GENERAL_CALL_ADDRESS, b->io, len, b->io, 0);
}

static void feed(pn_bridge_t *b, pn_hal_t *hal, uint8_t address)
{
    b->io[0] = PNEUMO_I2C_FEED;
    (void)hal_i2c_transfer(hal, address, b->io, 1, b->io, 0);
}

/* CHECK or APPLY `n` entries (all for `address`) on the device: 0 if accepted, else the refusal code with
 * the register it names in *reg. */
static uint8_t device_pairs(pn_bridge_t *b, pn_hal_t *hal, uint8_t command, uint8_t address,
                            const pn_sync_entry_t *entries, uint8_t n, uint8_t *reg)
{
    uint8_t len = 2;
    uint8_t status;
    uint8_t i;
    b->io[0] = command;
    b->io[1] = n;
    for (i = 0; i < n; i++) {
        b->io[len] = entries[i].reg;
        pn_put_u32(b->io + len + 1, entries[i].raw);
        len = (uint8_t)(len + 1u + PNEUMO_WIRE_VALUE_SIZE);
    }
    status = hal_i2c_transfer(hal, address, b->io, len, b->io, 1u + PNEUMO_I2C_WRITE_RESULT_SIZE);
    *reg = PNEUMO_NO_REGISTER;
    if (status == PN_I2C_NACK) {
        return PNEUMO_ERR_NO_SUCH_BOARD;
    }
    if (status != PN_I2C_ACK || b->io[0] != PNEUMO_I2C_WRITE_RESULT_SIZE) {
        return PNEUMO_ERR_BUS_TIMEOUT;
    }
    *reg = b->io[2];
    return b->io[1];
}

/* ---- frames for the host ---------------------------------------------------------------------------- */

static void send_held_telemetry(pn_bridge_t *b, pn_hal_t *hal);

static void emit(pn_bridge_t *b, pn_hal_t *hal, const uint8_t *frame, uint8_t len, uint8_t telemetry)
{
    if (len == 0u) {
        return;
    }
    if (hal_uart_write(hal, frame, len) < len && telemetry) {
        b->telemetry_dropped++; /* the link is full: a lost telemetry frame, counted, never a blocked tick */
        return;
    }
    b->frames_out++;
}

static uint8_t error_reply(pn_bridge_t *b, uint8_t address, uint8_t seq, uint8_t code, uint8_t reg, uint8_t board)
{
    return pn_encode_error_reply(b->out, address, seq, code, reg, board);
}

/* ---- the reply cache (protocol/reply_cache.py) ------------------------------------------------------ */

static pn_cache_entry_t *cache_find(pn_bridge_t *b, uint8_t address)
{
    uint8_t i;
    for (i = 0; i < PN_BRIDGE_CACHE_SLOTS; i++) {
        if (b->cache[i].used && b->cache[i].address == address) {
            return &b->cache[i];
        }
    }
    return 0;
}

static uint8_t cacheable(const pn_bridge_t *b, uint8_t address)
{
    return (uint8_t)(address == PNEUMO_GENERAL_CALL_ADDRESS || address == PNEUMO_BRIDGE_ADDRESS ||
                     is_device(b, address));
}

static void cache_store(pn_bridge_t *b, const pn_frame_t *request, uint16_t crc, uint8_t body_len)
{
    pn_cache_entry_t *entry = cache_find(b, request->address);
    uint8_t i;
    if (!cacheable(b, request->address)) {
        return;
    }
    for (i = 0; entry == 0 && i < PN_BRIDGE_CACHE_SLOTS; i++) {
        if (!b->cache[i].used) {
            entry = &b->cache[i];
        }
    }
    if (entry == 0) {
        return;
    }
    entry->used = 1;
    entry->address = request->address;
    entry->seq = request->seq;
    entry->body_len = body_len;
    entry->crc = crc;
    entry->reply_len = 0;
}

static void cache_forget(pn_bridge_t *b, uint8_t address)
{
    pn_cache_entry_t *entry = cache_find(b, address);
    if (entry != 0) {
        entry->used = 0;
    }
}

/* ---- the bridge's own requests ---------------------------------------------------------------------- */

static uint8_t serve_identify(pn_bridge_t *b, uint8_t seq)
{
    pn_identity_t id;
    uint32_t firmware = reg_get_index(b, PN_BRG_I_FIRMWARE_VERSION);
    id.protocol_major = PNEUMO_PROTOCOL_MAJOR;
    id.protocol_minor = PNEUMO_PROTOCOL_MINOR;
    id.device_kind = PNEUMO_KIND_BRIDGE;
    id.firmware_major = (uint8_t)(firmware >> 16);
    id.firmware_minor = (uint8_t)(firmware >> 8);
    id.firmware_patch = (uint8_t)firmware;
    id.board_id = reg_get_index(b, PN_BRG_I_BOARD_ID);
    id.capabilities = (uint16_t)reg_get_index(b, PN_BRG_I_CAPABILITIES);
    return pn_encode_identify_reply(b->out, PNEUMO_BRIDGE_ADDRESS, seq, &id);
}

static uint8_t serve_read(pn_bridge_t *b, const pn_frame_t *f)
{
    pn_regval_t pairs[PNEUMO_MAX_READ_REGISTERS];
    uint8_t i;
    for (i = 0; i < f->count; i++) {
        uint8_t reg = pn_frame_reg(f, i);
        int16_t index = pn_reg_find(&brg_table, reg);
        pn_reg_t entry;
        if (index < 0) {
            return error_reply(b, PNEUMO_BRIDGE_ADDRESS, f->seq, PNEUMO_ERR_UNKNOWN_REGISTER, reg, PNEUMO_BRIDGE_ADDRESS);
        }
        pn_reg_entry(&brg_table, (uint8_t)index, &entry);
        if (!(entry.flags & PN_REG_READABLE)) {
            return error_reply(b, PNEUMO_BRIDGE_ADDRESS, f->seq, PNEUMO_ERR_WRITE_ONLY, reg, PNEUMO_BRIDGE_ADDRESS);
        }
        pairs[i].reg = reg;
    }
    refresh(b);
    for (i = 0; i < f->count; i++) {
        pairs[i].raw = reg_get_index(b, (uint8_t)pn_reg_find(&brg_table, pairs[i].reg));
    }
    return pn_encode_pairs(b->out, PNEUMO_BRIDGE_ADDRESS, PNEUMO_MSG_READ_REPLY, f->seq, pairs, f->count);
}

static uint8_t serve_write(pn_bridge_t *b, pn_hal_t *hal, const pn_frame_t *f)
{
    uint8_t i;
    uint8_t j;
    pn_regval_t pair;
    pn_regval_t other;
    for (i = 0; i < f->count; i++) {
        int16_t index;
        pn_reg_t entry;
        uint8_t code = 0;
        pn_frame_pair(f, i, &pair);
        index = pn_reg_find(&brg_table, pair.reg);
        if (index < 0) {
            code = PNEUMO_ERR_UNKNOWN_REGISTER;
        } else {
            pn_reg_entry(&brg_table, (uint8_t)index, &entry);
            if (!(entry.flags & PN_REG_WRITABLE)) {
                code = PNEUMO_ERR_READ_ONLY;
            } else if (!pn_reg_in_range(&entry, pair.raw)) {
                code = PNEUMO_ERR_OUT_OF_RANGE;
            }
        }
        for (j = 0; code == 0u && j < i; j++) {
            pn_frame_pair(f, j, &other);
            if (other.reg == pair.reg) {
                code = PNEUMO_ERR_BAD_VALUE;
            }
        }
        if (code != 0u) {
            return error_reply(b, PNEUMO_BRIDGE_ADDRESS, f->seq, code, pair.reg, PNEUMO_BRIDGE_ADDRESS);
        }
    }
    for (i = 0; i < f->count; i++) {
        pn_frame_pair(f, i, &pair);
        if (pair.reg == PN_BRG_CREDIT_TICKS) {
            b->credit = pair.raw > UINT32_MAX - b->credit ? UINT32_MAX : b->credit + pair.raw;
        } else {
            if (pair.reg == PN_BRG_TELEMETRY_PERIOD || pair.reg == PN_BRG_TELEMETRY_BATCH) {
                send_held_telemetry(b, hal); /* the frame held was packed for the old stream */
            }
            reg_set_index(b, (uint8_t)pn_reg_find(&brg_table, pair.reg), pair.raw);
            if (pair.reg == PN_BRG_TELEMETRY_PERIOD) {
                b->stream_period = (uint16_t)pair.raw;
            }
        }
    }
    return pn_encode_write_reply(b->out, PNEUMO_BRIDGE_ADDRESS, f->seq, b->tick);
}

/* NO_SUCH_BOARD / BAD_VALUE naming the first absent or repeated board of a StreamConfig or KeepAlive list
 * (into b->out, returning its length), or 0 when every board is on the bus once. */
static uint8_t listed_boards_issue(pn_bridge_t *b, const pn_frame_t *f)
{
    uint8_t i;
    uint8_t j;
    for (i = 0; i < f->count; i++) {
        uint8_t board = pn_frame_board(f, i);
        if (!is_board(b, board)) {
            return error_reply(b, PNEUMO_BRIDGE_ADDRESS, f->seq, PNEUMO_ERR_NO_SUCH_BOARD, PNEUMO_NO_REGISTER, board);
        }
        for (j = 0; j < i; j++) {
            if (pn_frame_board(f, j) == board) {
                return error_reply(b, PNEUMO_BRIDGE_ADDRESS, f->seq, PNEUMO_ERR_BAD_VALUE, PNEUMO_NO_REGISTER, board);
            }
        }
    }
    return 0;
}

static uint8_t serve_stream_config(pn_bridge_t *b, pn_hal_t *hal, const pn_frame_t *f)
{
    uint8_t issue = listed_boards_issue(b, f);
    uint8_t i;
    if (issue != 0u) {
        return issue;
    }
    send_held_telemetry(b, hal);
    if (f->count == 0u) {
        for (i = 0; i < b->board_count; i++) {
            b->stream[i] = b->boards[i];
        }
        b->stream_count = b->board_count;
    } else {
        /* ascending, whatever the host listed: a host reads a frame's ticks from that order */
        b->stream_count = 0;
        for (i = 0; i < f->count; i++) {
            uint8_t board = pn_frame_board(f, i);
            uint8_t j = b->stream_count++;
            for (; j > 0u && b->stream[j - 1u] > board; j--) {
                b->stream[j] = b->stream[j - 1u];
            }
            b->stream[j] = board;
        }
    }
    b->stream_period = pn_frame_stream_period(f);
    reg_set_index(b, PN_BRG_I_TELEMETRY_PERIOD, b->stream_period);
    return pn_encode_write_reply(b->out, PNEUMO_BRIDGE_ADDRESS, f->seq, b->tick);
}

static uint8_t serve_bridge(pn_bridge_t *b, pn_hal_t *hal, const pn_frame_t *f)
{
    switch (f->type) {
    case PNEUMO_MSG_IDENTIFY_REQUEST:
        return serve_identify(b, f->seq);
    case PNEUMO_MSG_READ_REQUEST:
        return serve_read(b, f);
    case PNEUMO_MSG_WRITE_REQUEST:
        return serve_write(b, hal, f);
    case PNEUMO_MSG_STREAM_CONFIG:
        return serve_stream_config(b, hal, f);
    case PNEUMO_MSG_KEEPALIVE: {
        uint8_t issue = listed_boards_issue(b, f);
        return issue != 0u ? issue : pn_encode_write_reply(b->out, PNEUMO_BRIDGE_ADDRESS, f->seq, b->tick);
    }
    default:
        return error_reply(b, PNEUMO_BRIDGE_ADDRESS, f->seq, PNEUMO_ERR_UNKNOWN_MESSAGE, PNEUMO_NO_REGISTER,
                           PNEUMO_BRIDGE_ADDRESS);
    }
}

/* ---- SyncWrite -------------------------------------------------------------------------------------- */

static uint8_t accept_sync(pn_bridge_t *b, pn_hal_t *hal, const pn_frame_t *f)
{
    pn_scheduled_t *slot;
    pn_sync_entry_t entry;
    uint32_t at_tick = pn_frame_sync_at_tick(f);
    uint32_t due;
    uint8_t i;
    uint8_t j;
    uint8_t start;
    uint8_t at;
    if (at_tick != 0u && at_tick < b->tick) {
        return error_reply(b, PNEUMO_GENERAL_CALL_ADDRESS, f->seq, PNEUMO_ERR_TOO_LATE, PNEUMO_NO_REGISTER,
                           PNEUMO_GENERAL_CALL_ADDRESS);
    }
    if (b->queue_len >= PNEUMO_SYNC_QUEUE_DEPTH) {
        return error_reply(b, PNEUMO_GENERAL_CALL_ADDRESS, f->seq, PNEUMO_ERR_QUEUE_FULL, PNEUMO_NO_REGISTER,
                           PNEUMO_GENERAL_CALL_ADDRESS);
    }
    /* group the entries by device, each device where it first appears, into the free slot */
    slot = &b->queue[b->queue_len];
    slot->count = 0;
    for (i = 0; i < f->count; i++) {
        pn_sync_entry_t first;
        uint8_t seen = 0;
        pn_frame_sync_entry(f, i, &first);
        for (j = 0; j < slot->count; j++) {
            seen |= (uint8_t)(slot->entries[j].board == first.board);
        }
        for (j = i; !seen && j < f->count; j++) {
            pn_frame_sync_entry(f, j, &entry);
            if (entry.board == first.board) {
                slot->entries[slot->count++] = entry;
            }
        }
    }
    /* check each device's entries (CHECK), in that order */
    for (start = 0; start < slot->count; start = at) {
        uint8_t board = slot->entries[start].board;
        uint8_t code;
        uint8_t reg;
        for (at = start; at < slot->count && slot->entries[at].board == board; at++) {
        }
        if (!is_device(b, board)) {
            code = board != PNEUMO_BRIDGE_ADDRESS ? PNEUMO_ERR_NO_SUCH_BOARD : PNEUMO_ERR_BAD_VALUE;
            return error_reply(b, PNEUMO_GENERAL_CALL_ADDRESS, f->seq, code, PNEUMO_NO_REGISTER, board);
        }
        code = device_pairs(b, hal, PNEUMO_I2C_CHECK, board, slot->entries + start, (uint8_t)(at - start), &reg);
        if (code != 0u) {
            return error_reply(b, PNEUMO_GENERAL_CALL_ADDRESS, f->seq, code, reg, board);
        }
    }
    due = at_tick == 0u ? b->tick : at_tick;
    slot->due = due;
    slot->order = b->arrivals++;
    /* keep the queue sorted by (due, arrival): the new one moves down past every later-due one */
    for (i = b->queue_len; i > 0u && b->queue[i - 1u].due > due; i--) {
        pn_scheduled_t tmp = b->queue[i - 1u];
        b->queue[i - 1u] = b->queue[i];
        b->queue[i] = tmp;
    }
    b->queue_len++;
    return pn_encode_write_reply(b->out, PNEUMO_GENERAL_CALL_ADDRESS, f->seq, b->tick);
}

static void apply_due_syncs(pn_bridge_t *b, pn_hal_t *hal)
{
    while (b->queue_len > 0u && b->queue[0].due <= b->tick) {
        const pn_scheduled_t *s = &b->queue[0];
        uint8_t start;
        uint8_t at;
        uint8_t i;
        for (start = 0; start < s->count; start = at) {
            uint8_t reg;
            for (at = start; at < s->count && s->entries[at].board == s->entries[start].board; at++) {
            }
            if (device_pairs(b, hal, PNEUMO_I2C_APPLY, s->entries[start].board, s->entries + start,
                             (uint8_t)(at - start), &reg) != 0u) {
                b->sync_failed++;
            }
        }
        for (i = 1; i < b->queue_len; i++) {
            b->queue[i - 1u] = b->queue[i];
        }
        b->queue_len--;
    }
}

/* ---- requests --------------------------------------------------------------------------------------- */

/* Feed the watchdog of each board the request is for: a request at its address, a SyncWrite entry for it,
 * a KeepAlive listing it (only if every listed board is on the bus, once). */
static void feed_watchdogs(pn_bridge_t *b, pn_hal_t *hal, const pn_frame_t *f)
{
    uint8_t i;
    uint8_t j;
    if (is_board(b, f->address)) {
        feed(b, hal, f->address);
    } else if (f->type == PNEUMO_MSG_SYNC_WRITE) {
        pn_sync_entry_t entry;
        pn_sync_entry_t earlier;
        for (i = 0; i < f->count; i++) {
            uint8_t first = 1;
            pn_frame_sync_entry(f, i, &entry);
            for (j = 0; j < i; j++) {
                pn_frame_sync_entry(f, j, &earlier);
                first = (uint8_t)(first && earlier.board != entry.board);
            }
            if (first && is_board(b, entry.board)) {
                feed(b, hal, entry.board);
            }
        }
    } else if (f->type == PNEUMO_MSG_KEEPALIVE && f->address == PNEUMO_BRIDGE_ADDRESS) {
        for (i = 0; i < f->count; i++) {
            if (!is_board(b, pn_frame_board(f, i))) {
                return;
            }
            for (j = 0; j < i; j++) {
                if (pn_frame_board(f, j) == pn_frame_board(f, i)) {
                    return;
                }
            }
        }
        for (i = 0; i < f->count; i++) {
            feed(b, hal, pn_frame_board(f, i));
        }
    }
}

/* A request FORWARDed to its device; the device's reply body framed into b->out. */
static uint8_t forward(pn_bridge_t *b, pn_hal_t *hal, const pn_frame_t *f, uint8_t body_len)
{
    const uint8_t *body = f->payload - PNEUMO_HEADER_SIZE;
    uint8_t status;
    uint8_t n;
    uint8_t i;
    b->io[0] = PNEUMO_I2C_FORWARD;
    for (i = 0; i < body_len; i++) {
        b->io[1 + i] = body[i];
    }
    status = hal_i2c_transfer(hal, f->address, b->io, (uint8_t)(body_len + 1u), b->io, PNEUMO_I2C_MAX_TRANSFER);
    if (status == PN_I2C_NACK) {
        return error_reply(b, f->address, f->seq, PNEUMO_ERR_NO_SUCH_BOARD, PNEUMO_NO_REGISTER, f->address);
    }
    n = b->io[0];
    if (status != PN_I2C_ACK || n < PNEUMO_MIN_BODY || n > PNEUMO_MAX_BODY ||
        pn_crc_register(b->io + 1, n) != PNEUMO_CRC_RESIDUE) {
        return error_reply(b, f->address, f->seq, PNEUMO_ERR_BUS_TIMEOUT, PNEUMO_NO_REGISTER, f->address);
    }
    n = pn_cobs_encode(b->io + 1, n, b->out);
    b->out[n] = PNEUMO_FRAME_DELIMITER;
    return (uint8_t)(n + 1u);
}

static uint8_t serve(pn_bridge_t *b, pn_hal_t *hal, const pn_frame_t *f, uint8_t body_len)
{
    if (f->type == PNEUMO_MSG_SYNC_WRITE) {
        return accept_sync(b, hal, f);
    }
    if (f->address == PNEUMO_BRIDGE_ADDRESS) {
        return serve_bridge(b, hal, f);
    }
    if (is_device(b, f->address)) {
        return forward(b, hal, f, body_len);
    }
    return error_reply(b, f->address, f->seq, PNEUMO_ERR_NO_SUCH_BOARD, PNEUMO_NO_REGISTER, f->address);
}

static void handle(pn_bridge_t *b, pn_hal_t *hal, const pn_event_t *ev)
{
    const pn_frame_t *f = &ev->frame;
    uint8_t body_len;
    uint16_t crc;
    pn_cache_entry_t *cached;
    uint8_t len;
    if (ev->kind != PN_FRAME_OK) {
        if (ev->reply_code != 0u && ev->has_header) {
            len = error_reply(b, f->address, f->seq, ev->reply_code, PNEUMO_NO_REGISTER, f->address);
            emit(b, hal, b->out, len, 0);
        }
        return;
    }
    b->frames_in++;
    feed_watchdogs(b, hal, f);
    if (f->type == PNEUMO_MSG_IDENTIFY_REQUEST && f->address == PNEUMO_BRIDGE_ADDRESS) {
        /* a new session starts by identifying the bridge: its first SyncWrite must not match the old
         * session's last one and be taken for a retry */
        cache_forget(b, PNEUMO_GENERAL_CALL_ADDRESS);
    }
    body_len = (uint8_t)(PNEUMO_HEADER_SIZE + f->payload_len + PNEUMO_CRC_SIZE);
    crc = pn_get_u16(f->payload + f->payload_len);
    cached = cache_find(b, f->address);
    if (cached != 0 && cached->seq == f->seq && cached->body_len == body_len && cached->crc == crc &&
        cached->reply_len != 0u) {
        b->retries_answered++;
        emit(b, hal, cached->reply, cached->reply_len, 0);
        return;
    }
    if (f->type == PNEUMO_MSG_WRITE_REQUEST || f->type == PNEUMO_MSG_SYNC_WRITE) {
        b->writes_served++;
    }
    len = serve(b, hal, f, body_len);
    cache_store(b, f, crc, body_len);
    cached = cache_find(b, f->address);
    if (cached != 0) {
        uint8_t i;
        for (i = 0; i < len; i++) {
            cached->reply[i] = b->out[i];
        }
        cached->reply_len = len;
    }
    emit(b, hal, b->out, len, 0);
}

void pn_bridge_receive(pn_bridge_t *b, pn_hal_t *hal, const uint8_t *data, uint16_t len)
{
    pn_event_t ev;
    uint16_t i;
    for (i = 0; i < len; i++) {
        if (pn_decoder_push(&b->decoder, data[i], &ev)) {
            handle(b, hal, &ev);
        }
    }
}

/* ---- the tick --------------------------------------------------------------------------------------- */

static void send_telemetry(pn_bridge_t *b, pn_hal_t *hal, uint32_t tick, const uint8_t *samples, uint8_t len)
{
    pn_writer_t w;
    uint8_t k;
    pn_writer_begin(&w, PNEUMO_BRIDGE_ADDRESS, PNEUMO_MSG_TELEMETRY, b->telemetry_seq);
    pn_writer_u32(&w, tick);
    for (k = 0; k < len; k++) {
        pn_writer_u8(&w, samples[k]);
    }
    k = pn_writer_finish(&w, b->out);
    emit(b, hal, b->out, k, 1);
    b->telemetry_seq++;
}

static void send_held_telemetry(pn_bridge_t *b, pn_hal_t *hal)
{
    if (b->held_ticks != 0u) {
        send_telemetry(b, hal, b->held_tick, b->held, b->held_len);
        b->held_ticks = 0;
        b->held_len = 0;
    }
}

/* One SAMPLE read of `board` appended to `to` at `at`; 1 if it answered. */
static uint8_t read_sample(pn_bridge_t *b, pn_hal_t *hal, uint8_t board, uint8_t *to)
{
    uint8_t k;
    b->io[0] = PNEUMO_I2C_SAMPLE;
    if (hal_i2c_transfer(hal, board, b->io, 1, b->io, 1u + PNEUMO_BOARD_SAMPLE_SIZE) != PN_I2C_ACK ||
        b->io[0] != PNEUMO_BOARD_SAMPLE_SIZE) {
        return 0; /* a board that does not answer loses its sample (a gap on the host) */
    }
    for (k = 0; k < PNEUMO_BOARD_SAMPLE_SIZE; k++) {
        to[k] = b->io[1u + k];
    }
    return 1;
}

/* Whole ticks of 1-2 boards are held until a frame carries TELEMETRY_BATCH of them, or as many as fit; a
 * tick with a board missing is sent alone, after the ticks held (emulator/bus/telemetry_frames.py). */
static uint8_t batch_telemetry(pn_bridge_t *b, pn_hal_t *hal)
{
    uint8_t per_frame = (uint8_t)reg_get_index(b, PN_BRG_I_TELEMETRY_BATCH);
    uint8_t at = b->held_len;
    uint8_t whole = 1;
    uint8_t i;
    if ((uint16_t)per_frame * b->stream_count > PNEUMO_MAX_TELEMETRY_SAMPLES) {
        per_frame = (uint8_t)(PNEUMO_MAX_TELEMETRY_SAMPLES / b->stream_count);
    }
    if (per_frame < 2u) {
        return 0;
    }
    for (i = 0; i < b->stream_count; i++) {
        if (read_sample(b, hal, b->stream[i], b->held + at)) {
            at = (uint8_t)(at + PNEUMO_BOARD_SAMPLE_SIZE);
        } else {
            whole = 0;
        }
    }
    if (!whole) {
        uint8_t held = b->held_len;
        if (b->held_ticks != 0u) {
            send_telemetry(b, hal, b->held_tick, b->held, held);
        }
        send_telemetry(b, hal, b->tick, b->held + held, (uint8_t)(at - held));
        b->held_ticks = 0;
        b->held_len = 0;
        return 1;
    }
    if (b->held_ticks == 0u) {
        b->held_tick = b->tick;
    }
    b->held_len = at;
    if (++b->held_ticks >= per_frame) {
        send_held_telemetry(b, hal);
    }
    return 1;
}

static void gather_telemetry(pn_bridge_t *b, pn_hal_t *hal)
{
    uint8_t *samples = b->held; /* free once what it held is sent: no second buffer on a small core's stack */
    uint8_t start;
    uint8_t i;
    if (batch_telemetry(b, hal)) {
        return;
    }
    send_held_telemetry(b, hal);
    for (start = 0; start < b->stream_count; start = (uint8_t)(start + PNEUMO_MAX_TELEMETRY_SAMPLES)) {
        uint8_t len = 0;
        for (i = start; i < b->stream_count && i < start + PNEUMO_MAX_TELEMETRY_SAMPLES; i++) {
            if (read_sample(b, hal, b->stream[i], samples + len)) {
                len = (uint8_t)(len + PNEUMO_BOARD_SAMPLE_SIZE);
            }
        }
        send_telemetry(b, hal, b->tick, samples, len);
    }
}

void pn_bridge_tick(pn_bridge_t *b, pn_hal_t *hal)
{
    if (b->queue_len > 0u && b->queue[0].due <= b->tick) {
        apply_due_syncs(b, hal);
    }
    b->io[0] = PNEUMO_I2C_TICK;
    (void)general_call(b, hal, 1);
    if (b->stream_period != 0u && b->tick % b->stream_period == 0u && b->stream_count != 0u) {
        gather_telemetry(b, hal);
    }
    if (b->held_ticks != 0u && b->credit == 0u && reg_get_index(b, PN_BRG_I_TIME_MODE) == PNEUMO_TIME_LOCKSTEP) {
        send_held_telemetry(b, hal); /* the last granted tick: the host waits for what is held */
    }
    b->tick++;
}

void pn_bridge_set_lateness(pn_bridge_t *b, pn_hal_t *hal, uint32_t last_us, uint32_t max_us)
{
    uint8_t realtime = (uint8_t)(reg_get_index(b, PN_BRG_I_TIME_MODE) == PNEUMO_TIME_REALTIME);
    b->io[0] = PNEUMO_I2C_LATENESS;
    pn_put_u32(b->io + 1, last_us);
    pn_put_u32(b->io + 5, max_us);
    b->io[9] = (uint8_t)(realtime && last_us > PN_FW_US_PER_TICK);
    (void)general_call(b, hal, PNEUMO_I2C_LATENESS_SIZE);
}

void pn_bridge_safe_shutdown(pn_bridge_t *b, pn_hal_t *hal)
{
    b->queue_len = 0;
    b->io[0] = PNEUMO_I2C_STOP;
    (void)general_call(b, hal, 1);
}

uint8_t pn_bridge_take_credit(pn_bridge_t *b)
{
    if (b->credit == 0u) {
        return 0;
    }
    b->credit--;
    return 1;
}

void pn_bridge_note_dropped(pn_bridge_t *b, uint32_t n)
{
    b->telemetry_dropped += n;
}

/* ---- power-up --------------------------------------------------------------------------------------- */

void pn_bridge_init(pn_bridge_t *b, pn_hal_t *hal, const pn_board_identity_t *identity)
{
    uint8_t *p = (uint8_t *)b;
    size_t i;
    uint8_t address;
    for (i = 0; i < sizeof *b; i++) {
        p[i] = 0;
    }
    pn_decoder_init(&b->decoder, PN_ACCEPT_REQUESTS);
    pn_store_defaults(b->storage, &brg_table);
    reg_set_index(b, PN_BRG_I_PROTOCOL_VERSION, ((uint32_t)PNEUMO_PROTOCOL_MAJOR << 8) | PNEUMO_PROTOCOL_MINOR);
    reg_set_index(b, PN_BRG_I_FIRMWARE_VERSION, ((uint32_t)identity->firmware_major << 16) |
                                                    ((uint32_t)identity->firmware_minor << 8) |
                                                    identity->firmware_patch);
    reg_set_index(b, PN_BRG_I_BOARD_ID, identity->board_id);
    reg_set_index(b, PN_BRG_I_CAPABILITIES, identity->capabilities);
    reg_set_index(b, PN_BRG_I_FIRMWARE_TARGET, identity->target);
    reg_set_index(b, PN_BRG_I_FIRMWARE_BUILD, identity->build);
    /* the bus scan: an empty write to every actuator address, then the fixture's */
    for (address = PNEUMO_ACTUATOR_ADDRESS_MIN; address <= PNEUMO_ACTUATOR_ADDRESS_MAX; address++) {
        if (b->board_count < PN_BRIDGE_MAX_BOARDS && hal_i2c_transfer(hal, address, b->io, 0, b->io, 0) == PN_I2C_ACK) {
            b->boards[b->board_count++] = address;
        }
    }
    b->fixture = (uint8_t)(hal_i2c_transfer(hal, PNEUMO_FIXTURE_ADDRESS, b->io, 0, b->io, 0) == PN_I2C_ACK);
    for (i = 0; i < b->board_count; i++) {
        b->stream[i] = b->boards[i];
    }
    b->stream_count = b->board_count;
}
