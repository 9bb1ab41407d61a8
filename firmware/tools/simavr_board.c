/* simavr_board.c: the actuator board's flashable ATmega328P image (targets/avr, actuator.elf) in simavr,
 * wired to the emulator: a shared library the emulator drives through ctypes (emulator/cfirmware/avr.py).
 *
 * What the image sees is what the pins of an Uno would see (pin map: targets/avr/pn_hal_avr.h):
 * - I2C: this file is the bus master and models the ATmega328P's TWI slave at the register level (TWCR,
 *   TWSR, TWDR, TWAR; the status codes of the datasheet's slave receiver and transmitter tables): each byte
 *   takes 9 clocks at PNEUMO_I2C_BIT_RATE_HZ, the TWI interrupt is raised with the state's status and the
 *   master waits while TWINT is set (the slave stretches the clock until its handler clears it). simavr's
 *   own TWI model is message-level and has no general call, so its registers are taken over here.
 * - encoder: the A and B pins (PD2, PD3) toggled in quadrature, one edge per count, spread evenly over the
 *   time they are given (the rod's motion over a tick);
 * - force: a 16-bit bipolar SPI ADC behind chip select PB0, whose code is the 11-bit count n_p x 32;
 * - valves: the duty read back from Timer0's compare registers where the pins are PWM outputs;
 * - address jumpers PC0..PC3, and the EEPROM (the board's identity block is written as avrdude would).
 *
 * Time is the AVR's cycle counter at 16 MHz; simavr's sleep is replaced by a no-op, so a sleeping AVR
 * advances to its next timer event at once (simavr's own sleep waits in wall time). */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_eeprom.h"
#include "avr_ioport.h"
#include "avr_spi.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_io.h"
#include "sim_irq.h"

#include "pneumo_protocol.h"

#define F_CPU_HZ 16000000u
#define TWI_VECTOR 24u
#define R_TWSR 0xB9u
#define R_TWAR 0xBAu
#define R_TWDR 0xBBu
#define R_TWCR 0xBCu
#define TWINT 0x80u
#define TWEA 0x40u
#define TWSTO 0x10u
#define TWEN 0x04u
#define R_DDRD 0x2Au
#define R_TCCR0A 0x44u
#define R_OCR0A 0x47u
#define R_OCR0B 0x48u
#define R_PORTB 0x25u
#define STRETCH_LIMIT 2000000u /* cycles a handler may hold the clock before the bus counts as stuck */

enum { SIM_ACK = 0, SIM_NACK = 1, SIM_TIMEOUT = 2, SIM_STUCK = 3, SIM_CRASHED = 4 };

typedef struct pn_sim {
    avr_t *avr;
    elf_firmware_t firmware;
    avr_int_vector_t twi;
    uint32_t byte_cycles;      /* one byte and its acknowledge on the bus */
    uint8_t jumpers;           /* address jumpers to GND (bit set: pulled low) */
    /* encoder */
    int32_t encoder_at;        /* counts the pins have shown since the board's power-up */
    int32_t encoder_target;
    uint8_t encoder_phase;     /* 0..3 along the quadrature cycle */
    uint32_t edge_cycles;      /* spacing of the edges under way */
    avr_irq_t *pin_a;
    avr_irq_t *pin_b;
    int8_t *script_steps;      /* scripted edges: direction of each, and the cycles before it */
    uint32_t *script_gaps;
    uint32_t script_len;
    uint32_t script_at;
    /* force ADC */
    uint16_t adc_code;
    uint8_t adc_byte;          /* which byte of the conversion the next SPI transfer reads */
    avr_irq_t *spi_in;
    /* statistics */
    uint64_t handler_cycles;   /* cycles with the TWI flag set (the handler's work on the bus) */
} pn_sim_t;

static int run_cycles(pn_sim_t *sim, uint64_t cycles);

/* ---- the TWI slave's registers ------------------------------------------------------------------------ */

static void twcr_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    pn_sim_t *sim = param;
    uint8_t flag = (uint8_t)(avr->data[addr] & TWINT);
    if (v & TWINT) { /* writing one clears the flag: the handler is done, the clock is released */
        flag = 0;
        avr_clear_interrupt(avr, &sim->twi);
    }
    avr->data[addr] = (uint8_t)((v & (uint8_t) ~(TWINT | TWSTO)) | flag); /* TWSTO: a slave's recovery, done */
}

static void twsr_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    avr->data[addr] = (uint8_t)((avr->data[addr] & 0xF8u) | (v & 0x03u)); /* the status bits are read-only */
}

static int run_one(pn_sim_t *sim)
{
    int state = avr_run(sim->avr);
    return state == cpu_Crashed || state == cpu_Done ? -1 : 0;
}

/* Run until the handler has cleared TWINT: the slave's clock stretch. */
static int wait_handler(pn_sim_t *sim)
{
    avr_t *avr = sim->avr;
    uint64_t start = avr->cycle;
    while (avr->data[R_TWCR] & TWINT) {
        if (run_one(sim) < 0) {
            return SIM_CRASHED;
        }
        if (avr->cycle - start > STRETCH_LIMIT) {
            return SIM_STUCK;
        }
    }
    sim->handler_cycles += avr->cycle - start;
    return SIM_ACK;
}

/* The TWI reaches `status`: the status register, the flag and the interrupt, then the handler runs. */
static int twi_event(pn_sim_t *sim, uint8_t status)
{
    avr_t *avr = sim->avr;
    avr->data[R_TWSR] = (uint8_t)((avr->data[R_TWSR] & 0x03u) | status);
    avr_raise_interrupt(avr, &sim->twi);
    avr->data[R_TWCR] |= TWINT;
    return wait_handler(sim);
}

static int bus_time(pn_sim_t *sim, uint32_t bytes)
{
    return run_cycles(sim, (uint64_t)bytes * sim->byte_cycles);
}

/* Would the slave acknowledge this address byte now? */
static int addressed(pn_sim_t *sim, uint8_t address)
{
    uint8_t twcr = sim->avr->data[R_TWCR];
    uint8_t twar = sim->avr->data[R_TWAR];
    if ((twcr & (TWEN | TWEA)) != (TWEN | TWEA)) {
        return 0;
    }
    return address == 0u ? (twar & 1u) != 0u : address == (uint8_t)(twar >> 1);
}

/* One write of the master: START, address, bytes, then STOP (or the repeated START of a read, which the
 * slave sees the same way). */
static int master_write(pn_sim_t *sim, uint8_t address, const uint8_t *data, uint8_t len)
{
    uint8_t general = (uint8_t)(address == 0u);
    uint8_t i;
    int rc = bus_time(sim, 1);
    if (rc != SIM_ACK) {
        return rc;
    }
    if (!addressed(sim, address)) {
        return SIM_NACK;
    }
    if ((rc = twi_event(sim, general ? 0x70u : 0x60u)) != SIM_ACK) {
        return rc;
    }
    for (i = 0; i < len; i++) {
        uint8_t ack = (uint8_t)((sim->avr->data[R_TWCR] & TWEA) != 0u);
        if ((rc = bus_time(sim, 1)) != SIM_ACK) {
            return rc;
        }
        sim->avr->data[R_TWDR] = data[i];
        if (!ack) { /* the byte is NACKed: the slave leaves the transaction, the master stops */
            rc = twi_event(sim, general ? 0x98u : 0x88u);
            return rc == SIM_ACK ? SIM_TIMEOUT : rc;
        }
        if ((rc = twi_event(sim, general ? 0x90u : 0x80u)) != SIM_ACK) {
            return rc;
        }
    }
    return twi_event(sim, 0xA0u);
}

/* One read of the master: the length byte, then that many bytes (for a length of 0, the busy answer, one
 * more byte, so the master ends on a NACK as it must), the master acknowledging all but its last byte.
 * out gets [length][data] (at most cap bytes). SIM_ACK with *length set, or SIM_NACK when the address is
 * not acknowledged. */
static int master_read(pn_sim_t *sim, uint8_t address, uint8_t *out, uint8_t cap, uint8_t *length)
{
    avr_t *avr = sim->avr;
    uint8_t still_addressed = 1;
    uint16_t reads;
    uint16_t k;
    int rc = bus_time(sim, 1);
    if (rc != SIM_ACK) {
        return rc;
    }
    if (address == 0u || !addressed(sim, address)) {
        return SIM_NACK;
    }
    if ((rc = twi_event(sim, 0xA8u)) != SIM_ACK) {
        return rc;
    }
    *length = avr->data[R_TWDR];
    reads = *length == 0u ? 2u : (uint16_t)(1u + *length);
    for (k = 0; k < reads; k++) {
        uint8_t byte = still_addressed ? avr->data[R_TWDR] : 0xFFu;
        uint8_t slave_more = (uint8_t)((avr->data[R_TWCR] & TWEA) != 0u);
        uint8_t master_ack = (uint8_t)(k + 1u < reads);
        if ((rc = bus_time(sim, 1)) != SIM_ACK) {
            return rc;
        }
        if (k < cap && k <= *length) {
            out[k] = byte;
        }
        if (!still_addressed) {
            continue; /* the slave let the lines go after its last byte: the master reads 0xFF */
        }
        if (!master_ack) {
            rc = twi_event(sim, 0xC0u); /* data transmitted, NOT ACK received */
        } else if (slave_more) {
            rc = twi_event(sim, 0xB8u); /* data transmitted, ACK received: the handler loads the next */
        } else {
            rc = twi_event(sim, 0xC8u); /* its last byte, ACK received: the slave is no longer addressed */
            still_addressed = 0;
        }
        if (rc != SIM_ACK) {
            return rc;
        }
    }
    return SIM_ACK;
}

/* ---- encoder, force ADC ------------------------------------------------------------------------------ */

static const uint8_t quadrature_levels[4] = {0u, 1u, 3u, 2u}; /* bit 0 = A, bit 1 = B; A leads B counting up */

static void encoder_step(pn_sim_t *sim, int8_t step)
{
    uint8_t levels;
    sim->encoder_at += step;
    sim->encoder_phase = (uint8_t)((sim->encoder_phase + (step > 0 ? 1u : 3u)) & 3u);
    levels = quadrature_levels[sim->encoder_phase];
    avr_raise_irq(sim->pin_a, levels & 1u); /* one of the two changes: one edge */
    avr_raise_irq(sim->pin_b, (levels >> 1) & 1u);
}

static avr_cycle_count_t encoder_edge(avr_t *avr, avr_cycle_count_t when, void *param)
{
    pn_sim_t *sim = param;
    (void)avr;
    if (sim->encoder_at == sim->encoder_target) {
        return 0;
    }
    encoder_step(sim, sim->encoder_target > sim->encoder_at ? 1 : -1);
    return sim->encoder_at == sim->encoder_target ? 0 : when + sim->edge_cycles;
}

static avr_cycle_count_t scripted_edge(avr_t *avr, avr_cycle_count_t when, void *param)
{
    pn_sim_t *sim = param;
    (void)avr;
    if (sim->script_at >= sim->script_len) {
        return 0;
    }
    encoder_step(sim, sim->script_steps[sim->script_at]);
    sim->encoder_target = sim->encoder_at;
    sim->script_at++;
    return sim->script_at < sim->script_len ? when + sim->script_gaps[sim->script_at] : 0;
}

static void spi_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pn_sim_t *sim = param;
    uint8_t selected = (uint8_t)((sim->avr->data[R_PORTB] & 1u) == 0u);
    uint8_t reply = 0xFFu; /* nobody selected: MISO floats high */
    (void)irq;
    (void)value;
    if (selected) {
        reply = sim->adc_byte == 0u ? (uint8_t)(sim->adc_code >> 8) : (uint8_t)sim->adc_code;
        sim->adc_byte ^= 1u;
    }
    avr_raise_irq(sim->spi_in, reply);
}

static void chip_select(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pn_sim_t *sim = param;
    (void)irq;
    if (value == 0u) {
        sim->adc_byte = 0; /* a conversion is read from its first byte after the falling edge */
    }
}

/* ---- running ------------------------------------------------------------------------------------------ */

/* simavr's messages (the ELF loader's "Loaded ... .text", peripheral notes) would land on the emulator's
 * stdout, which carries its --json line: only errors go out, to stderr */
static void quiet_logger(avr_t *avr, const int level, const char *format, va_list ap)
{
    (void)avr;
    if (level <= LOG_ERROR) {
        vfprintf(stderr, format, ap);
    }
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

static avr_cycle_count_t wake(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    return 0;
}

static int run_cycles(pn_sim_t *sim, uint64_t cycles)
{
    avr_t *avr = sim->avr;
    uint64_t end = avr->cycle + cycles;
    if (cycles == 0u) {
        return SIM_ACK;
    }
    avr_cycle_timer_cancel(avr, wake, sim);
    avr_cycle_timer_register(avr, cycles, wake, sim); /* a sleeping core wakes here at the latest */
    while (avr->cycle < end) {
        if (run_one(sim) < 0) {
            return SIM_CRASHED;
        }
    }
    return SIM_ACK;
}

/* The pins the harness drives, after power-up or a reset (a level is raised through its opposite first:
 * simavr passes on only changes, and a reset cleared the port registers the levels land in). */
static void drive_pin(avr_irq_t *irq, uint8_t level)
{
    avr_raise_irq(irq, level ? 0u : 1u);
    avr_raise_irq(irq, level);
}

static void power_up(pn_sim_t *sim)
{
    avr_t *avr = sim->avr;
    uint8_t bit;
    uint8_t levels = quadrature_levels[sim->encoder_phase];
    avr->data[R_TWSR] = 0xF8u; /* no state */
    for (bit = 0; bit < 4u; bit++) { /* a jumper to GND reads 0 */
        drive_pin(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), bit), ((sim->jumpers >> bit) & 1u) ? 0u : 1u);
    }
    sim->encoder_at = 0; /* the board's count starts at zero where the rod is now */
    sim->encoder_target = 0;
    drive_pin(sim->pin_a, levels & 1u);
    drive_pin(sim->pin_b, (levels >> 1) & 1u);
    sim->adc_byte = 0;
}

static void attach(pn_sim_t *sim)
{
    avr_t *avr = sim->avr;
    avr->sleep = no_sleep;
    /* the TWI's registers and vector are this file's (see the top) */
    sim->twi.vector = TWI_VECTOR;
    sim->twi.enable = (avr_regbit_t)AVR_IO_REGBIT(R_TWCR, 0);
    sim->twi.raised = (avr_regbit_t)AVR_IO_REGBIT(R_TWCR, 7);
    sim->twi.raise_sticky = 1;
    avr_register_vector(avr, &sim->twi);
    avr->io[AVR_DATA_TO_IO(R_TWCR)].w.c = twcr_write;
    avr->io[AVR_DATA_TO_IO(R_TWCR)].w.param = sim;
    avr->io[AVR_DATA_TO_IO(R_TWCR)].r.c = NULL;
    avr->io[AVR_DATA_TO_IO(R_TWSR)].w.c = twsr_write;
    avr->io[AVR_DATA_TO_IO(R_TWSR)].w.param = sim;
    avr->io[AVR_DATA_TO_IO(R_TWSR)].r.c = NULL;
    avr->io[AVR_DATA_TO_IO(R_TWDR)].w.c = NULL;
    avr->io[AVR_DATA_TO_IO(R_TWDR)].r.c = NULL;
    sim->pin_a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
    sim->pin_b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 3);
    sim->spi_in = avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_OUTPUT), spi_out, sim);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 0), chip_select, sim);
    power_up(sim);
}

/* ---- the library's interface (emulator/cfirmware/avr.py) ---------------------------------------------- */

pn_sim_t *pn_sim_open(const char *elf, uint8_t address_jumpers);
void pn_sim_close(pn_sim_t *sim);
void pn_sim_reset(pn_sim_t *sim);
uint64_t pn_sim_cycle(const pn_sim_t *sim);
int pn_sim_run(pn_sim_t *sim, uint64_t cycles);
int pn_sim_run_until_sleep(pn_sim_t *sim, uint64_t max_cycles);
uint8_t pn_sim_twi_enabled(const pn_sim_t *sim);
void pn_sim_read(const pn_sim_t *sim, uint16_t address, uint8_t *out, uint16_t len);
void pn_sim_write(pn_sim_t *sim, uint16_t address, const uint8_t *data, uint16_t len);
int pn_sim_eeprom(pn_sim_t *sim, uint16_t offset, const uint8_t *data, uint16_t len);
void pn_sim_set_adc(pn_sim_t *sim, int16_t count);
void pn_sim_encoder_move(pn_sim_t *sim, int32_t target, uint32_t edge_cycles);
int32_t pn_sim_encoder_left(const pn_sim_t *sim);
int pn_sim_encoder_script(pn_sim_t *sim, const int8_t *steps, const uint32_t *gaps, uint32_t n);
int32_t pn_sim_encoder_counts(const pn_sim_t *sim);
int pn_sim_read_answer(pn_sim_t *sim, uint8_t address, uint8_t *rx, uint8_t rx_cap, uint32_t poll_cycles,
                       uint32_t timeout_cycles, uint64_t *answer_cycles);
int16_t pn_sim_duty(const pn_sim_t *sim);
int pn_sim_write_transaction(pn_sim_t *sim, uint8_t address, const uint8_t *tx, uint8_t len,
                             uint32_t poll_cycles, uint32_t timeout_cycles);
int pn_sim_transfer(pn_sim_t *sim, uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                    uint8_t rx_cap, uint32_t poll_cycles, uint32_t timeout_cycles, uint64_t *answer_cycles);
uint64_t pn_sim_handler_cycles(const pn_sim_t *sim);

pn_sim_t *pn_sim_open(const char *elf, uint8_t address_jumpers)
{
    pn_sim_t *sim = calloc(1, sizeof *sim);
    if (sim == NULL) {
        return NULL;
    }
    avr_global_logger_set(quiet_logger);
    if (elf_read_firmware(elf, &sim->firmware) != 0) {
        free(sim);
        return NULL;
    }
    sim->avr = avr_make_mcu_by_name("atmega328p");
    if (sim->avr == NULL) {
        free(sim);
        return NULL;
    }
    avr_init(sim->avr);
    sim->avr->frequency = F_CPU_HZ;
    sim->avr->log = 0;
    avr_load_firmware(sim->avr, &sim->firmware);
    sim->byte_cycles = (uint32_t)(9ull * F_CPU_HZ / PNEUMO_I2C_BIT_RATE_HZ);
    sim->jumpers = address_jumpers;
    attach(sim);
    return sim;
}

void pn_sim_close(pn_sim_t *sim)
{
    if (sim != NULL) {
        avr_terminate(sim->avr);
        free(sim->script_steps);
        free(sim->script_gaps);
        free(sim);
    }
}

/* A power cycle: the core and its peripherals reset (the EEPROM keeps its content), the pins driven again,
 * the board's encoder count back at zero with the rod where it is. */
void pn_sim_reset(pn_sim_t *sim)
{
    avr_cycle_timer_cancel(sim->avr, encoder_edge, sim);
    avr_cycle_timer_cancel(sim->avr, scripted_edge, sim);
    sim->script_len = 0;
    avr_reset(sim->avr);
    power_up(sim);
}

uint64_t pn_sim_cycle(const pn_sim_t *sim)
{
    return sim->avr->cycle;
}

int pn_sim_run(pn_sim_t *sim, uint64_t cycles)
{
    return run_cycles(sim, cycles);
}

/* Run until the core sleeps with nothing pending (the main loop's idle), at most max_cycles. */
int pn_sim_run_until_sleep(pn_sim_t *sim, uint64_t max_cycles)
{
    avr_t *avr = sim->avr;
    uint64_t start = avr->cycle;
    do {
        if (run_one(sim) < 0) {
            return SIM_CRASHED;
        }
        if (avr->cycle - start > max_cycles) {
            return SIM_STUCK;
        }
    } while (avr->state != cpu_Sleeping || avr_has_pending_interrupts(avr));
    return SIM_ACK;
}

uint8_t pn_sim_twi_enabled(const pn_sim_t *sim)
{
    return (uint8_t)((sim->avr->data[R_TWCR] & (TWEN | TWEA)) == (TWEN | TWEA));
}

void pn_sim_read(const pn_sim_t *sim, uint16_t address, uint8_t *out, uint16_t len)
{
    memcpy(out, sim->avr->data + address, len);
}

void pn_sim_write(pn_sim_t *sim, uint16_t address, const uint8_t *data, uint16_t len)
{
    memcpy(sim->avr->data + address, data, len);
}

/* Program EEPROM bytes (as avrdude -U eeprom:w would). Through the EEPROM model's own buffer, which the
 * GET ioctl hands out when given none (its status is -1 even then): the SET ioctl refuses the last byte
 * and prints to stdout. */
int pn_sim_eeprom(pn_sim_t *sim, uint16_t offset, const uint8_t *data, uint16_t len)
{
    avr_eeprom_desc_t desc;
    desc.ee = NULL;
    desc.offset = 0;
    desc.size = 0;
    (void)avr_ioctl(sim->avr, AVR_IOCTL_EEPROM_GET, &desc);
    if (desc.ee == NULL ||
        (uint32_t)offset + len > (uint32_t)sim->avr->e2end + 1u) {
        return -1;
    }
    memcpy(desc.ee + offset, data, len);
    return 0;
}

void pn_sim_set_adc(pn_sim_t *sim, int16_t count)
{
    sim->adc_code = (uint16_t)((uint16_t)count << 5);
}

/* Move the encoder to `target` counts (from the board's power-up), one edge every edge_cycles from now. */
void pn_sim_encoder_move(pn_sim_t *sim, int32_t target, uint32_t edge_cycles)
{
    avr_cycle_timer_cancel(sim->avr, encoder_edge, sim);
    sim->encoder_target = target;
    sim->edge_cycles = edge_cycles > 0u ? edge_cycles : 1u;
    if (sim->encoder_at != target) {
        avr_cycle_timer_register(sim->avr, sim->edge_cycles, encoder_edge, sim);
    }
}

int32_t pn_sim_encoder_left(const pn_sim_t *sim)
{
    int32_t left = sim->encoder_target - sim->encoder_at;
    return left < 0 ? -left : left;
}

/* Edges at scripted times: edge k moves the count by steps[k] (+1 or -1) gaps[k] cycles after edge k-1
 * (the first gaps[0] cycles from now): interrupts at chosen points of whatever the image does then. */
int pn_sim_encoder_script(pn_sim_t *sim, const int8_t *steps, const uint32_t *gaps, uint32_t n)
{
    avr_cycle_timer_cancel(sim->avr, scripted_edge, sim);
    free(sim->script_steps);
    free(sim->script_gaps);
    sim->script_steps = malloc(n ? n : 1u);
    sim->script_gaps = malloc(sizeof(uint32_t) * (n ? n : 1u));
    if (sim->script_steps == NULL || sim->script_gaps == NULL) {
        return -1;
    }
    memcpy(sim->script_steps, steps, n);
    memcpy(sim->script_gaps, gaps, sizeof(uint32_t) * n);
    sim->script_len = n;
    sim->script_at = 0;
    if (n > 0u) {
        avr_cycle_timer_register(sim->avr, gaps[0] > 0u ? gaps[0] : 1u, scripted_edge, sim);
    }
    return 0;
}

/* The count the encoder pins have shown since the board's power-up (edges delivered). */
int32_t pn_sim_encoder_counts(const pn_sim_t *sim)
{
    return sim->encoder_at;
}

/* The valves' duty as the pins drive them: Timer0's compare values where the PWM is on an output. */
int16_t pn_sim_duty(const pn_sim_t *sim)
{
    const uint8_t *d = sim->avr->data;
    int16_t extend = (d[R_TCCR0A] & 0x80u) && (d[R_DDRD] & 0x40u) ? d[R_OCR0A] : 0;
    int16_t retract = (d[R_TCCR0A] & 0x20u) && (d[R_DDRD] & 0x20u) ? d[R_OCR0B] : 0;
    return (int16_t)(extend - retract);
}

/* The master's write with NACK and retry: the address retried every poll_cycles while it is NACKed, up
 * to timeout_cycles. SIM_ACK, SIM_NACK (never acknowledged), SIM_TIMEOUT (a data byte NACKed). */
int pn_sim_write_transaction(pn_sim_t *sim, uint8_t address, const uint8_t *tx, uint8_t len,
                             uint32_t poll_cycles, uint32_t timeout_cycles)
{
    uint64_t start = sim->avr->cycle;
    for (;;) {
        int rc = master_write(sim, address, tx, len);
        if (rc != SIM_NACK) {
            return rc;
        }
        if (sim->avr->cycle - start > timeout_cycles) {
            return SIM_NACK;
        }
        if ((rc = run_cycles(sim, poll_cycles)) != SIM_ACK) {
            return rc;
        }
    }
}

/* The answer to the write just made: reads every poll_cycles while it is busy (length 0), up to
 * timeout_cycles from now. rx gets [length][data] (rx[0] = 0 on a timeout); *answer_cycles the time from
 * now to the read that got the answer. SIM_ACK, SIM_TIMEOUT, or SIM_NACK (no read ever acknowledged). */
int pn_sim_read_answer(pn_sim_t *sim, uint8_t address, uint8_t *rx, uint8_t rx_cap, uint32_t poll_cycles,
                       uint32_t timeout_cycles, uint64_t *answer_cycles)
{
    uint64_t written = sim->avr->cycle;
    uint8_t length = 0;
    int acknowledged = 0;
    *answer_cycles = 0;
    for (;;) {
        uint64_t asked = sim->avr->cycle;
        int rc = master_read(sim, address, rx, rx_cap, &length);
        if (rc == SIM_ACK && length != 0u) {
            *answer_cycles = asked - written;
            return SIM_ACK;
        }
        if (rc != SIM_ACK && rc != SIM_NACK) {
            return rc;
        }
        acknowledged |= rc == SIM_ACK;
        if (sim->avr->cycle - written > timeout_cycles) {
            *answer_cycles = sim->avr->cycle - written;
            if (rx_cap > 0u) {
                rx[0] = 0;
            }
            return acknowledged ? SIM_TIMEOUT : SIM_NACK;
        }
        if ((rc = run_cycles(sim, poll_cycles)) != SIM_ACK) {
            return rc;
        }
    }
}

/* A transaction with an answer: the write (the address retried while NACKed), then its answer. A board
 * that acknowledged the write but none of the reads was busy all along (it does not acknowledge its own
 * address while it handles a write): a timeout, as the bridge's master sees it. */
int pn_sim_transfer(pn_sim_t *sim, uint8_t address, const uint8_t *tx, uint8_t tx_len, uint8_t *rx,
                    uint8_t rx_cap, uint32_t poll_cycles, uint32_t timeout_cycles, uint64_t *answer_cycles)
{
    int rc = pn_sim_write_transaction(sim, address, tx, tx_len, poll_cycles, timeout_cycles);
    *answer_cycles = 0;
    if (rc != SIM_ACK) {
        return rc;
    }
    rc = pn_sim_read_answer(sim, address, rx, rx_cap, poll_cycles, timeout_cycles, answer_cycles);
    return rc == SIM_NACK ? SIM_TIMEOUT : rc;
}

uint64_t pn_sim_handler_cycles(const pn_sim_t *sim)
{
    return sim->handler_cycles;
}
