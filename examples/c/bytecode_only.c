/* A controller linked against the bytecode-only RPL library (built with
 * `cargo build --release -p rpl-capi --no-default-features`): no
 * compiler inside, so it loads a program `rpl build` made, and refuses
 * source, saying why.
 *
 *   rpl build examples/patrol.rpl -o patrol.rplc
 *   cc examples/c/bytecode_only.c -Icapi/include target/release/librpl_c.a \
 *      -lpthread -ldl -lm -o controller && ./controller patrol.rplc
 */
#include <stdio.h>
#include <stdlib.h>
#include "rpl.h"

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s program.rplc\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    static unsigned char bytes[1 << 20];
    size_t n = fread(bytes, 1, sizeof bytes, f);
    fclose(f);

    /* Source is refused: this library has no compiler. */
    RplVm *vm = NULL;
    RplStatus s = rpl_vm_new_source("@T every 1s;", "t.rpl", rpl_linker_new(), 10000, &vm, NULL, 0);
    char why[256];
    rpl_last_error(why, sizeof why);
    printf("source: %s (%s)\n", rpl_status_str(s), why);

    RplLinker *l = rpl_linker_new();
    rpl_linker_allow_missing(l, true);
    RplConfig *config = rpl_config_new();
    rpl_config_set_start_us(config, 9LL * 3600 * 1000000);
    s = rpl_vm_new_bytecode_config(bytes, n, l, config, &vm, why, sizeof why);
    rpl_config_free(config);
    if (s != RPL_STATUS_OK) {
        fprintf(stderr, "cannot load (%s): %s\n", rpl_status_str(s), why);
        return 1;
    }
    size_t records = 0;
    for (int tick = 0; tick < 200; tick++) {
        if (rpl_vm_tick(vm) != RPL_STATUS_OK) {
            return 1;
        }
        records += rpl_vm_record_count(vm);
    }
    RplValue ticks;
    s = rpl_vm_global(vm, "ticks", &ticks);
    printf("bytecode: %zu records in 200 ticks; ticks = %lld (%s)\n", records,
           (long long)ticks.i, rpl_status_str(s));
    rpl_vm_free(vm);
    return 0;
}
