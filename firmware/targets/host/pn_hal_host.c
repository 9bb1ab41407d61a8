/* pn_hal_host.c: the HAL on the host, where the emulator runs the firmware as a shared library.
 *
 * The sensors are whatever the caller last stored, the valves keep the last duty; the UART and the I2C
 * master go to the caller's functions when it connected some (the emulator: its endpoint and its I2C bus,
 * emulator/cfirmware/bridge.py), else the UART is a pair of byte buffers and the I2C bus acknowledges
 * nobody; the non-volatile store is a block of memory that outlives pn_board_reset (the emulator's "power
 * cycle"); the I2C slave side is a one-write queue and an answer buffer. Enough for a Python test or
 * simulation to drive a board or a bridge through the same calls a target makes. There are no interrupts
 * on the host: the critical section, the watchdog and the idle wait do nothing, and the emulator's device
 * clock, not a timer, runs the ticks. Host only: the function pointers are an indirect call the target
 * builds' stack bound refuses. */
#include "pn_actuator.h"
#include "pn_hal.h"

#define HOST_UART_BYTES 256
#define HOST_NV_BYTES 1024

/* the emulator's I2C bus: the transaction's status (ACK 0, NACK 1, timeout 2), the answer in rx */
typedef uint8_t (*pn_host_i2c_fn)(uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                                  uint8_t rx_len);
/* the emulator's endpoint: one whole frame for the host */
typedef void (*pn_host_uart_fn)(const uint8_t *data, uint8_t len);

struct pn_hal {
    pn_host_i2c_fn i2c;
    pn_host_uart_fn uart;
    int32_t encoder;
    int16_t adc;
    int16_t duty;
    uint16_t rx_len;
    uint16_t rx_at;
    uint16_t tx_len;
    uint8_t ticks;
    uint8_t slave_waiting;
    uint8_t answer_len;
    uint8_t rx[HOST_UART_BYTES];
    uint8_t tx[HOST_UART_BYTES];
    pn_i2c_write_t slave_write;   /* a view of slave_data */
    uint8_t slave_data[PNEUMO_I2C_MAX_TRANSFER];
    uint8_t answer[PN_HAL_I2C_ANSWER_BYTES];
    uint8_t nv[HOST_NV_BYTES];
};

size_t pn_host_hal_size(void);
size_t pn_host_actuator_size(void);
void pn_host_hal_init(pn_hal_t *hal);
void pn_host_hal_connect(pn_hal_t *hal, pn_host_i2c_fn i2c, pn_host_uart_fn uart);
void pn_host_hal_sensors(pn_hal_t *hal, int32_t encoder, int16_t adc);
int16_t pn_host_hal_duty(const pn_hal_t *hal);
void pn_host_hal_add_ticks(pn_hal_t *hal, uint8_t n);
uint8_t pn_host_hal_slave_put(pn_hal_t *hal, const uint8_t *data, uint8_t len, uint8_t general_call);
uint8_t pn_host_hal_slave_answer(const pn_hal_t *hal, uint8_t *out);

size_t pn_host_hal_size(void)
{
    return sizeof(struct pn_hal);
}

size_t pn_host_actuator_size(void)
{
    return sizeof(pn_actuator_t);
}

void pn_host_hal_init(pn_hal_t *hal)
{
    uint8_t *p = (uint8_t *)hal;
    size_t i;
    for (i = 0; i < sizeof *hal; i++) {
        p[i] = 0;
    }
    for (i = 0; i < HOST_NV_BYTES; i++) {
        hal->nv[i] = 0xFFu; /* erased */
    }
}

void pn_host_hal_connect(pn_hal_t *hal, pn_host_i2c_fn i2c, pn_host_uart_fn uart)
{
    hal->i2c = i2c;
    hal->uart = uart;
}

void pn_host_hal_sensors(pn_hal_t *hal, int32_t encoder, int16_t adc)
{
    hal->encoder = encoder;
    hal->adc = adc;
}

int16_t pn_host_hal_duty(const pn_hal_t *hal)
{
    return hal->duty;
}

/* ---- critical sections, time, idle, watchdog: nothing to do on the host ------------------------------ */

pn_irq_state_t hal_irq_save(void)
{
    return 0;
}

void hal_irq_restore(pn_irq_state_t state)
{
    (void)state;
}

void pn_host_hal_add_ticks(pn_hal_t *hal, uint8_t n)
{
    hal->ticks = (uint8_t)(hal->ticks + n < hal->ticks ? 255u : hal->ticks + n);
}

uint8_t hal_tick_take(pn_hal_t *hal)
{
    uint8_t n = hal->ticks;
    hal->ticks = 0;
    return n;
}

uint16_t hal_time_us(pn_hal_t *hal)
{
    (void)hal;
    return 0;
}

void hal_idle(pn_hal_t *hal)
{
    (void)hal;
}

void hal_watchdog_feed(pn_hal_t *hal)
{
    (void)hal;
}

/* ---- valves and sensors ------------------------------------------------------------------------------ */

void hal_pwm_set(pn_hal_t *hal, int16_t duty)
{
    hal->duty = duty;
}

int32_t hal_encoder_read(pn_hal_t *hal)
{
    return hal->encoder;
}

int16_t hal_adc_read(pn_hal_t *hal)
{
    return hal->adc;
}

/* ---- UART -------------------------------------------------------------------------------------------- */

uint8_t hal_uart_read(pn_hal_t *hal, uint8_t *byte)
{
    if (hal->rx_at >= hal->rx_len) {
        return 0;
    }
    *byte = hal->rx[hal->rx_at++];
    return 1;
}

uint8_t hal_uart_write(pn_hal_t *hal, const uint8_t *data, uint8_t len)
{
    uint8_t n = 0;
    if (hal->uart != 0) {
        hal->uart(data, len);
        return len;
    }
    while (n < len && hal->tx_len < HOST_UART_BYTES) {
        hal->tx[hal->tx_len++] = data[n++];
    }
    return n;
}

/* ---- I2C master -------------------------------------------------------------------------------------- */

uint8_t hal_i2c_transfer(pn_hal_t *hal, uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                         uint8_t rx_len)
{
    if (hal->i2c != 0) {
        return hal->i2c(address, tx, tx_len, rx, rx_len);
    }
    (void)address;
    (void)tx;
    (void)tx_len;
    (void)rx;
    (void)rx_len;
    return PN_I2C_NACK;
}

/* ---- I2C slave: the caller puts one write, the main loop takes it and answers -------------------------- */

uint8_t pn_host_hal_slave_put(pn_hal_t *hal, const uint8_t *data, uint8_t len, uint8_t general_call)
{
    uint8_t i;
    if (hal->slave_waiting || len > PNEUMO_I2C_MAX_TRANSFER) {
        return 0; /* NACK: the write is not taken */
    }
    for (i = 0; i < len; i++) {
        hal->slave_data[i] = data[i];
    }
    hal->slave_write.data = hal->slave_data;
    hal->slave_write.len = len;
    hal->slave_write.general_call = general_call;
    hal->slave_waiting = 1;
    if (!general_call) {
        hal->answer_len = 0; /* the answer belongs to the write it was built for */
    }
    return 1;
}

uint8_t pn_host_hal_slave_answer(const pn_hal_t *hal, uint8_t *out)
{
    uint8_t i;
    for (i = 0; i < hal->answer_len; i++) {
        out[i] = hal->answer[i];
    }
    return hal->answer_len;
}

const pn_i2c_write_t *hal_i2c_slave_take(pn_hal_t *hal)
{
    if (!hal->slave_waiting) {
        return NULL;
    }
    hal->slave_waiting = 0;
    return &hal->slave_write;
}

uint8_t *hal_i2c_slave_answer_begin(pn_hal_t *hal)
{
    hal->answer_len = 0;
    return hal->answer;
}

void hal_i2c_slave_answer_end(pn_hal_t *hal, uint8_t len)
{
    hal->answer_len = len;
}

/* ---- non-volatile store: memory ---------------------------------------------------------------------- */

uint16_t hal_nv_size(pn_hal_t *hal)
{
    (void)hal;
    return HOST_NV_BYTES;
}

uint8_t hal_nv_read(pn_hal_t *hal, uint16_t offset, uint8_t *data, uint16_t len)
{
    uint16_t i;
    if ((uint32_t)offset + len > HOST_NV_BYTES) {
        return PN_NV_RANGE;
    }
    for (i = 0; i < len; i++) {
        data[i] = hal->nv[offset + i];
    }
    return PN_NV_OK;
}

uint8_t hal_nv_write(pn_hal_t *hal, uint16_t offset, const uint8_t *data, uint16_t len)
{
    uint16_t i;
    if ((uint32_t)offset + len > HOST_NV_BYTES) {
        return PN_NV_RANGE;
    }
    for (i = 0; i < len; i++) {
        hal->nv[offset + i] = data[i];
    }
    return PN_NV_OK;
}
