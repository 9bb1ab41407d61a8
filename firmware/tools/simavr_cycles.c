/* simavr_cycles.c: run an ATmega328P image in simavr and report the cycles between the markers it writes.
 *
 * The image writes marker bytes to GPIOR0 (I/O 0x1E, data address 0x3E): 2k+1 opens section k, 2k+2
 * closes it; a byte written to GPIOR1 is printed as a value (results a test can check). It ends with
 * interrupts off and the CPU asleep. Before it runs, the SRAM between the end of .bss (argv[2]) and RAMEND
 * is painted; afterwards the deepest unpainted byte gives the stack actually used.
 *
 * usage: simavr_cycles IMAGE.elf BSS_END_HEX [MAX_CYCLES]
 * prints: "section K CYCLES", "value V", "stack BYTES", "cycles TOTAL", "state NAME". */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_io.h"

#define GPIOR0_DATA 0x3E
#define GPIOR1_DATA 0x4A
#define PAINT 0xA5u
#define SECTIONS 16

static avr_cycle_count_t opened[SECTIONS];

static void on_marker(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    avr->data[addr] = v;
    if (v == 0u || v > 2u * SECTIONS) {
        return;
    }
    if (v & 1u) {
        opened[(v - 1u) / 2u] = avr->cycle;
    } else {
        printf("section %u %llu\n", (unsigned)((v - 2u) / 2u), (unsigned long long)(avr->cycle - opened[(v - 2u) / 2u]));
    }
}

static void on_value(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    avr->data[addr] = v;
    printf("value %u\n", (unsigned)v);
}

int main(int argc, char **argv)
{
    static elf_firmware_t firmware;
    avr_t *avr;
    unsigned long bss_end;
    unsigned long long limit;
    unsigned long a;
    int state;
    if (argc < 3) {
        fprintf(stderr, "usage: %s IMAGE.elf BSS_END_HEX [MAX_CYCLES]\n", argv[0]);
        return 2;
    }
    bss_end = strtoul(argv[2], NULL, 16);
    limit = argc > 3 ? strtoull(argv[3], NULL, 10) : 100000000ull;
    if (elf_read_firmware(argv[1], &firmware) != 0) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (avr == NULL) {
        fprintf(stderr, "simavr has no atmega328p\n");
        return 2;
    }
    avr_init(avr);
    avr->frequency = 16000000u;
    avr->log = 0;
    avr_load_firmware(avr, &firmware);
    for (a = bss_end; a <= avr->ramend; a++) {
        avr->data[a] = PAINT;
    }
    avr_register_io_write(avr, GPIOR0_DATA, on_marker, NULL);
    avr_register_io_write(avr, GPIOR1_DATA, on_value, NULL);
    do {
        state = avr_run(avr);
    } while (state != cpu_Done && state != cpu_Crashed && avr->cycle < limit);
    for (a = bss_end; a <= avr->ramend && avr->data[a] == PAINT; a++) {
    }
    printf("stack %lu\n", (unsigned long)(avr->ramend + 1u - a));
    printf("cycles %llu\n", (unsigned long long)avr->cycle);
    printf("state %s\n", state == cpu_Done ? "done" : state == cpu_Crashed ? "crashed" : "limit");
    return state == cpu_Done ? 0 : 1;
}
