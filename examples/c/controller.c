/* A cart controller in C that embeds RPL through rpl.h: the program
 * cruises, and when the battery runs low it preempts the cruise, stops the
 * cart, docks it, waits until it is charged and lets the cruise go on. The
 * host simulates the battery, implements `drive` as a callback with a user
 * pointer, and completes the async `dock` action 50 ms after it starts.
 *
 *   cc examples/c/controller.c -Icapi/include target/debug/librpl_c.a \
 *      -lpthread -ldl -lm -o controller && ./controller
 */
#include <stdio.h>
#include <string.h>
#include "rpl.h"

static const char *PROGRAM =
    "sensor battery: float;\n"
    "extern fn drive(v: float) -> bool;\n"
    "extern async fn dock() -> bool;\n"
    "@Low [battery] { when battery < 0.2 { fire(); } }\n"
    "$Cruise { loop { let ok = drive(0.8); wait 100ms; } }\n"
    "$Charge { let ok = drive(0.0); let docked = dock(); log(\"docked\");\n"
    "          wait until battery > 0.9; log(\"charged\"); }\n"
    "@Start;\n"
    "#@Start { join $Cruise; }\n"
    "#(>>(Start)) @Low { join $Charge; }\n";

struct cart {
    double speed;
    int drive_calls;
    int stops;
};

static int32_t drive(void *user, const RplValue *args, size_t nargs,
                     RplValue *result, char *err, size_t err_len) {
    struct cart *c = user;
    if (nargs != 1 || args[0].ty != RPL_TYPE_FLOAT) {
        snprintf(err, err_len, "drive wants one float");
        return 1;
    }
    c->speed = args[0].f;
    c->drive_calls++;
    c->stops += c->speed == 0.0;
    result->ty = RPL_TYPE_BOOL;
    result->i = 1;
    return 0;
}

int main(void) {
    struct cart cart = {0.0, 0, 0};
    char err[512];
    RplLinker *l = rpl_linker_new();
    RplType float_param[] = {RPL_TYPE_FLOAT};
    rpl_linker_func(l, "drive", float_param, 1, RPL_TYPE_BOOL, drive, &cart);
    rpl_linker_async(l, "dock", NULL, 0, RPL_TYPE_BOOL);

    /* A typo found before the VM is made: the diagnostics as values. */
    RplDiagnostics *diags = rpl_check("sensor battery: float;\nvar low: bool = battery < ;\n", "typo.rpl");
    for (size_t i = 0; i < rpl_diagnostics_count(diags); i++) {
        RplDiagnostic d;
        rpl_diagnostics_get(diags, i, &d);
        printf("%s:%u:%u: %s %s\n", d.file, d.line, d.column, d.is_error ? "error" : "warning", d.code);
    }
    rpl_diagnostics_free(diags);

    /* 10 ms a tick from 08:00, a fixed seed, and room for 8 behaviours. */
    RplConfig *config = rpl_config_new();
    rpl_config_set_period_us(config, 10000);
    rpl_config_set_start_us(config, 8LL * 3600 * 1000000);
    rpl_config_set_seed(config, 42);
    rpl_config_set_limit(config, "threads", 8);
    RplVm *vm = NULL;
    RplStatus made = rpl_vm_new_source_config(PROGRAM, "cart.rpl", l, config, &vm, err, sizeof err);
    rpl_config_free(config);
    if (made != RPL_STATUS_OK) {
        fprintf(stderr, "cannot load (%s): %s\n", rpl_status_str(made), err);
        return 1;
    }
    uint32_t battery, start;
    rpl_vm_sensor(vm, "battery", &battery);
    rpl_vm_event(vm, "Start", &start);
    rpl_vm_inject(vm, start, NULL, 0);

    double level = 0.3;
    uint64_t dock_ticket = 0;
    int dock_due = -1, docked = 0, charged = 0;
    for (int tick = 0; tick < 400; tick++) {
        RplValue b = {RPL_TYPE_FLOAT, 0, level, NULL};
        rpl_vm_set_sensor(vm, battery, b);
        if (tick == dock_due) {
            RplValue ok = {RPL_TYPE_BOOL, 1, 0.0, NULL};
            rpl_vm_complete(vm, dock_ticket, &ok, NULL);
        }
        if (rpl_vm_tick(vm) != RPL_STATUS_OK) {
            rpl_vm_last_error(vm, err, sizeof err);
            fprintf(stderr, "tick %d: %s\n", tick, err);
            return 1;
        }
        for (size_t i = 0; i < rpl_vm_record_count(vm); i++) {
            const char *line = rpl_vm_record(vm, i);
            if (strstr(line, "\"kind\":\"event\"") || strstr(line, "\"kind\":\"log\"") ||
                strstr(line, "\"to\":\"preempted\"")) {
                printf("%s\n", line);
            }
            if (strstr(line, "\"docked\"")) docked = 1;
            if (strstr(line, "\"charged\"")) charged = 1;
        }
        for (size_t i = 0; i < rpl_vm_async_count(vm); i++) {
            uint32_t ext;
            size_t nargs;
            rpl_vm_async_call(vm, i, &dock_ticket, &ext, &nargs);
            dock_due = tick + 5; /* docking takes 50 ms */
        }
        /* The battery drains while driving and charges on the dock. */
        level += docked && !charged ? 0.01 : -0.001;
    }
    printf("speed %.1f after %d drive calls, %d stop; docked: %s; charged: %s\n", cart.speed,
           cart.drive_calls, cart.stops, docked ? "yes" : "no", charged ? "yes" : "no");
    /* The program's state, read back without JSON. */
    static const char *STATES[] = {"inactive", "running",  "waiting", "suspended",
                                   "preempted", "finished", "quit",    "faulted"};
    int32_t cruise = -1, charge = -1;
    rpl_vm_behaviour_state(vm, "Cruise", &cruise);
    rpl_vm_behaviour_state(vm, "Charge", &charge);
    RplStatus missing = rpl_vm_behaviour_state(vm, "Fly", &charge);
    printf("cruise %s, charge %s; $Fly: %s\n", STATES[cruise & 7], STATES[charge & 7],
           rpl_status_str(missing));
    rpl_vm_free(vm);
    return cart.speed == 0.8 && cart.stops == 1 && docked && charged ? 0 : 2;
}
