// The same replay from C++, through a small RAII wrapper (what a bridge such as lcm_position
// would hold as a member). Build like replay.c with g++ -std=c++17.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <vector>
#include "wtw.h"

__asm__(".section .rodata\n.balign 64\n.global wtw_blob_start\nwtw_blob_start:\n.incbin \"" WTW_BLOB
        "\"\n.global wtw_blob_end\nwtw_blob_end:\n.previous\n");
extern "C" const uint8_t wtw_blob_start[], wtw_blob_end[];

namespace wtw {
class Controller {
  public:
    explicit Controller(const uint8_t *blob, size_t len, const wtw_options &opts = wtw_default_options()) {
        wtw_controller *raw = nullptr;
        wtw_status s = wtw_create(blob, len, &opts, &raw);
        if (s != WTW_OK) throw std::runtime_error(wtw_status_str(s));
        handle_.reset(raw);
    }
    wtw_status reset(wtw_targets &out) { return wtw_reset(handle_.get(), &out); }
    wtw_status step(const wtw_sensors &s, const wtw_command &c, wtw_targets &out) {
        return wtw_step(handle_.get(), &s, &c, &out);
    }
    int fault() const { return wtw_fault_code(handle_.get()); }

  private:
    struct Destroy { void operator()(wtw_controller *c) const { wtw_destroy(c); } };
    std::unique_ptr<wtw_controller, Destroy> handle_;
};
}  // namespace wtw

struct Tick {
    int32_t kind, status;
    wtw_sensors sensors;
    wtw_command command;
    wtw_targets targets;
};

int main(int argc, char **argv) {
    if (argc != 2) { std::fprintf(stderr, "usage: replay_cpp ticks.bin\n"); return 2; }
    if (wtw_abi_size(0) != sizeof(wtw_sensors) || wtw_abi_size(2) != sizeof(wtw_targets)) return 3;
    std::ifstream in(argv[1], std::ios::binary);
    char magic[4];
    uint32_t count = 0;
    in.read(magic, 4);
    in.read(reinterpret_cast<char *>(&count), 4);
    if (!in || std::memcmp(magic, "WTWT", 4) != 0) { std::fprintf(stderr, "bad file\n"); return 2; }
    std::vector<Tick> ticks(count);
    in.read(reinterpret_cast<char *>(ticks.data()), count * sizeof(Tick));
    if (!in) { std::fprintf(stderr, "short file\n"); return 2; }

    wtw::Controller ctl(wtw_blob_start, size_t(wtw_blob_end - wtw_blob_start));
    int mismatches = 0, faults = 0;
    float worst = 0;
    for (const Tick &t : ticks) {
        wtw_targets out{};
        wtw_status st = t.kind == 1 ? ctl.reset(out) : ctl.step(t.sensors, t.command, out);
        const float *a = out.q_des, *b = t.targets.q_des;
        for (size_t i = 0; i < sizeof(wtw_targets) / sizeof(float); i++) {
            float d = std::fabs(a[i] - b[i]);
            if (!(d <= worst)) worst = d;
            // Bit-identical or a mismatch: -0 against +0 and NaN payloads count.
            if (std::memcmp(&a[i], &b[i], sizeof(float)) != 0) { mismatches++; break; }
        }
        if (int(st) != (t.kind == 1 ? 0 : t.status)) mismatches++;
        faults += st == WTW_ERR_FAULTED;
    }
    std::printf("replay (C++): %u ticks, %d faulted, max |target - rust| = %g, mismatches = %d\n", count, faults,
                worst, mismatches);
    return mismatches == 0 && faults > 0 ? 0 : 1;
}
