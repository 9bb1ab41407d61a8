/* pn_hal_host.c: the HAL on the host. The sensors are whatever the caller last stored, the valves keep
 * the last duty; the UART and the I2C bus go to the caller's functions when it connected some (the
 * emulator: its endpoint and its I2C bus, emulator/cfirmware/bridge.py), else the UART is a pair of byte
 * buffers and the I2C bus acknowledges nobody - enough for a Python test or simulation to drive a board or
 * a bridge through the same calls a target makes. Host only: the function pointers are an indirect call
 * the target builds' stack bound refuses. */
#include "pn_hal.h"

#define HOST_UART_BYTES 256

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
    uint8_t rx[HOST_UART_BYTES];
    uint8_t tx[HOST_UART_BYTES];
};

size_t pn_host_hal_size(void);
void pn_host_hal_connect(pn_hal_t *hal, pn_host_i2c_fn i2c, pn_host_uart_fn uart);

void pn_host_hal_connect(pn_hal_t *hal, pn_host_i2c_fn i2c, pn_host_uart_fn uart)
{
    hal->i2c = i2c;
    hal->uart = uart;
}
void pn_host_hal_sensors(pn_hal_t *hal, int32_t encoder, int16_t adc);
int16_t pn_host_hal_duty(const pn_hal_t *hal);

size_t pn_host_hal_size(void)
{
    return sizeof(struct pn_hal);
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
    return 1;
}
