// C++ smoke test: rpl.h compiles as C++ and its calls link and run.
#include <cstdio>
#include <string>
#include "rpl.h"

int main() {
    char err[256];
    RplLinker *l = rpl_linker_new();
    RplVm *vm = nullptr;
    const char *src = "@Go; $B { log(\"hello from C++\"); } #@Go { join $B; }";
    if (rpl_vm_new_source(src, "smoke.rpl", l, 10000, &vm, err, sizeof err) != RPL_STATUS_OK) {
        std::fprintf(stderr, "%s\n", err);
        return 1;
    }
    uint32_t go = 0;
    rpl_vm_event(vm, "Go", &go);
    rpl_vm_inject(vm, go, nullptr, 0);
    rpl_vm_tick(vm);
    bool seen = false;
    for (size_t i = 0; i < rpl_vm_record_count(vm); i++) {
        seen |= std::string(rpl_vm_record(vm, i)).find("hello from C++") != std::string::npos;
    }
    uint32_t none = 0;
    bool refused = rpl_vm_event(vm, "Nope", &none) == RPL_STATUS_HOST;
    rpl_vm_free(vm);
    std::printf("%s\n", seen && refused ? "ok" : "failed");
    return seen && refused ? 0 : 1;
}
