/* pn_bridge_loop.c: the bridge's main loop step on a target (see pn_bridge.h). The UART's interrupt handler
 * and the tick timer's only fill a ring and count periods; requests and ticks run here, one at a time, so
 * the I2C master and the frame buffers are only ever used from the main loop. */
#include "pn_bridge.h"

void pn_bridge_service(pn_bridge_t *b, pn_hal_t *hal)
{
    uint8_t byte;
    uint8_t periods;
    uint32_t late_us;
    while (hal_uart_read(hal, &byte)) {
        pn_bridge_receive(b, hal, &byte, 1);
    }
    periods = hal_tick_take(hal);
    if (periods == 0u) {
        return;
    }
    /* the loop fell behind when more than one period elapsed (a long bus transaction, a blocked UART): the
     * boards hear how late the first of the ticks that run now is (more than a period latches OVERRUN) */
    late_us = (uint32_t)(periods - 1u) * PN_FW_US_PER_TICK;
    if (late_us != b->late_us || late_us > b->max_late_us) {
        b->late_us = late_us;
        b->max_late_us = late_us > b->max_late_us ? late_us : b->max_late_us;
        pn_bridge_set_lateness(b, hal, b->late_us, b->max_late_us);
    }
    while (periods-- > 0u) {
        if (pn_bridge_read(b, PN_BRG_TIME_MODE) == PNEUMO_TIME_LOCKSTEP && !pn_bridge_take_credit(b)) {
            break;
        }
        pn_bridge_tick(b, hal);
        while (hal_uart_read(hal, &byte)) {
            pn_bridge_receive(b, hal, &byte, 1);
        }
    }
}
