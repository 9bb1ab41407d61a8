/* pn_bridge.h: the bridge (communication) board - the host's UART on one side, the I2C master on the other.
 *
 * The same behaviour as the Python bridge (emulator/bus/bridge.py, whose module doc describes it):
 * - bytes from the host (pn_bridge_receive, any chunking, from the main loop: the UART's interrupt handler
 *   only puts them into a ring, pn_bridge_service takes them out) are decoded; every valid request feeds
 *   the watchdog of each board it is for (a FEED transaction), a retry of the last request to an address
 *   is answered from the reply cache, anything else is served: the bridge's own requests here, a device's
 *   FORWARDed over I2C, a SyncWrite checked (CHECK) and queued;
 * - pn_bridge_tick runs one device tick: due SyncWrites applied (APPLY), the TICK general call (every
 *   board runs its control period), and telemetry gathered (SAMPLE) when the stream period is due;
 * - every frame for the host leaves through hal_uart_write, whole.
 * The devices are found by one bus scan at power-up (pn_bridge_init). All state is in pn_bridge_t. */
#ifndef PN_BRIDGE_H
#define PN_BRIDGE_H

#include "pn_board.h" /* the identity type and the I2C answer size the boards and the bridge share */
#include "pn_codec.h"
#include "pn_hal.h"
#include "pn_regs.h"

#ifndef PN_BRIDGE_MAX_BOARDS
#define PN_BRIDGE_MAX_BOARDS 16 /* actuator boards the scan keeps (the emulated bus holds up to 16) */
#endif
/* A reply cache entry per device, the bridge itself and the general call; a request to an address nobody
 * answers is never cached (its NO_SUCH_BOARD reply is the same when it is served again). */
#define PN_BRIDGE_CACHE_SLOTS (PN_BRIDGE_MAX_BOARDS + 3)

/* The last request to one address and the frame that answered it (protocol/reply_cache.py). */
typedef struct {
    uint16_t crc;       /* the request's CRC: with body_len, its fingerprint */
    uint8_t address;
    uint8_t used;
    uint8_t seq;
    uint8_t body_len;
    uint8_t reply_len;
    uint8_t reply[PNEUMO_MAX_WIRE_FRAME];
} pn_cache_entry_t;

/* One accepted SyncWrite: its entries grouped by device (in the order each device first appears). */
typedef struct {
    uint32_t due;
    uint32_t order;
    uint8_t count;
    pn_sync_entry_t entries[PNEUMO_MAX_SYNC_ENTRIES];
} pn_scheduled_t;

typedef struct {
    pn_decoder_t decoder;
    pn_cache_entry_t cache[PN_BRIDGE_CACHE_SLOTS];
    pn_scheduled_t queue[PNEUMO_SYNC_QUEUE_DEPTH];
    uint32_t tick;
    uint32_t credit;
    uint32_t arrivals;
    uint32_t frames_in;
    uint32_t frames_out;
    uint32_t telemetry_dropped;
    uint32_t sync_failed;
    uint32_t writes_served;      /* WriteRequests and SyncWrites served (not from the cache) */
    uint32_t retries_answered;   /* requests answered from the reply cache */
    uint32_t late_us;            /* on a target: how late the last tick ran (pn_bridge_service) */
    uint32_t max_late_us;        /* and the most so far */
    uint16_t stream_period;
    uint8_t storage[PN_BRG_STORAGE_SIZE];
    uint8_t boards[PN_BRIDGE_MAX_BOARDS];   /* actuator boards found by the scan, ascending */
    uint8_t stream[PN_BRIDGE_MAX_BOARDS];   /* boards streamed, in sample order */
    uint8_t board_count;
    uint8_t stream_count;
    uint8_t fixture;                         /* the fixture answered the scan */
    uint8_t queue_len;
    uint8_t telemetry_seq;
    uint32_t held_tick;                      /* the first of the ticks held for the next telemetry frame */
    uint8_t held_ticks;                      /* ticks held (TELEMETRY_BATCH; 0: none) */
    uint8_t held_len;                        /* their samples' bytes in held */
    uint8_t held[PNEUMO_MAX_TELEMETRY_SAMPLES * PNEUMO_BOARD_SAMPLE_SIZE];
    uint8_t out[PNEUMO_MAX_WIRE_FRAME];      /* the frame being sent */
    uint8_t io[PN_I2C_ANSWER_BUFFER];        /* one I2C transaction (write, then answer) */
} pn_bridge_t;

/* A bridge with its registers at their defaults and this identity; scans the bus through `hal`. */
void pn_bridge_init(pn_bridge_t *b, pn_hal_t *hal, const pn_board_identity_t *identity);
/* Bytes from the host, any chunking: every completed request is served at once. Main loop only: a decoded
 * frame is a view into the decoder's buffer, valid until the next byte is pushed. */
void pn_bridge_receive(pn_bridge_t *b, pn_hal_t *hal, const uint8_t *data, uint16_t len);
/* The bridge's main loop step on a target (app/pn_bridge_loop.c): every byte the UART received is decoded
 * and served, then one device tick per control period the tick timer counted (in lockstep only while the
 * host has granted credit). */
void pn_bridge_service(pn_bridge_t *b, pn_hal_t *hal);
/* One device tick. */
void pn_bridge_tick(pn_bridge_t *b, pn_hal_t *hal);
/* The device clock's lateness of the tick about to run (us) to every board; in real time, a tick more than
 * one period late latches their OVERRUN warning. */
void pn_bridge_set_lateness(pn_bridge_t *b, pn_hal_t *hal, uint32_t last_us, uint32_t max_us);
/* Every board idle now (a STOP general call), queued SyncWrites dropped. */
void pn_bridge_safe_shutdown(pn_bridge_t *b, pn_hal_t *hal);
/* Lockstep: consume one granted tick; 1 if there was one. */
uint8_t pn_bridge_take_credit(pn_bridge_t *b);
/* A bridge register's raw value now (the counters refreshed); 0 for an address without one. */
uint32_t pn_bridge_read(pn_bridge_t *b, uint8_t reg);
/* Set a register from the firmware side (TIME_MODE, SPEED_X100, BAUD at start-up): range checked, access
 * ignored; returns 0 if refused. */
uint8_t pn_bridge_set(pn_bridge_t *b, uint8_t reg, uint32_t raw);
/* The link could not deliver n telemetry frames (TELEMETRY_DROPPED). */
void pn_bridge_note_dropped(pn_bridge_t *b, uint32_t n);

#endif /* PN_BRIDGE_H */
