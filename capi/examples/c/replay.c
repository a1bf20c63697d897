/* Replays a recorded session through the C ABI and checks every target against the Rust
 * results. The weights blob is embedded in the executable (.incbin), 64-byte aligned.
 *   gcc -std=c11 -O2 -Icapi/include -DWTW_BLOB='"path/policy.wtwb"' replay.c libwtw_capi.a -lpthread -ldl -lm
 *   ./replay ticks.bin                                                                          */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stddef.h>
#include "wtw.h"

__asm__(".section .rodata\n.balign 64\n.global wtw_blob_start\nwtw_blob_start:\n.incbin \"" WTW_BLOB
        "\"\n.global wtw_blob_end\nwtw_blob_end:\n.previous\n");
extern const uint8_t wtw_blob_start[], wtw_blob_end[];

typedef struct {
    int32_t kind, status;
    wtw_sensors sensors;
    wtw_command command;
    wtw_targets targets;
} tick;

static int check_layout(void) {
    static const size_t offsets[9] = {
        offsetof(wtw_sensors, rpy), offsetof(wtw_sensors, quat), offsetof(wtw_sensors, gyro),
        offsetof(wtw_sensors, accel), offsetof(wtw_sensors, q), offsetof(wtw_sensors, qd),
        offsetof(wtw_sensors, tau_est), offsetof(wtw_sensors, foot_force), offsetof(wtw_sensors, timestamp_us)};
    int bad = wtw_abi_size(0) != sizeof(wtw_sensors) || wtw_abi_size(1) != sizeof(wtw_command) ||
              wtw_abi_size(2) != sizeof(wtw_targets) || wtw_abi_size(3) != sizeof(wtw_options);
    for (int k = 0; k < 9; k++) bad |= wtw_abi_size(10 + k) != offsets[k];
    if (bad) fprintf(stderr, "replay: wtw.h does not match the library's struct layout\n");
    return bad;
}

/* Values that differ in any bit (so -0 vs +0 and NaN payloads count): the replay must be exact. */
static int bit_mismatches(const wtw_targets *a, const wtw_targets *b) {
    const float *x = (const float *)a, *y = (const float *)b;
    int n = 0;
    for (size_t i = 0; i < sizeof(wtw_targets) / sizeof(float); i++) {
        uint32_t bx, by;
        memcpy(&bx, &x[i], 4);
        memcpy(&by, &y[i], 4);
        n += bx != by;
    }
    return n;
}

#ifdef WTW_ZERO_HISTORY_H
/* An outside reference for the first targets, written here from the spec rather than taken from
 * the Rust library: numpy's float64 actions of the stand-in policy for the all-zero history
 * (tests/data/wtw-standin-body, case "zeros"), through the deploy's action map in C - clip +-10,
 * x0.25 (hips x0.125), + the default pose, clamp to the joint limits, policy (FL,FR,RL,RR) to SDK
 * (FR,FL,RR,RL) order. wtw_reset must give them to 1e-5 rad, with kp 20 and kd 0.5. */
#include WTW_ZERO_HISTORY_H
static int check_zero_history(const wtw_targets *t) {
    static const double pose[12] = {0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5};
    static const double lo[3] = {-0.802851, -0.663, -2.696534}, hi[3] = {0.802851, 2.966, -0.916298};
    static const int to_sdk[4] = {1, 0, 3, 2}; /* policy leg -> SDK leg */
    int bad = 0;
    for (int i = 0; i < 12; i++) {
        double a = zero_history_actions[i];
        a = a > 10 ? 10 : a < -10 ? -10 : a;
        double q = pose[i] + (i % 3 == 0 ? 0.125 : 0.25) * a;
        q = q > hi[i % 3] ? hi[i % 3] : q < lo[i % 3] ? lo[i % 3] : q;
        int k = 3 * to_sdk[i / 3] + i % 3;
        if (!(fabs(t->q_des[k] - q) <= 1e-5) || t->kp[k] != 20.0f || t->kd[k] != 0.5f) {
            fprintf(stderr, "replay: joint %d (SDK %d): q_des %.7f, reference %.7f\n", i, k, t->q_des[k], q);
            bad = 1;
        }
    }
    return bad;
}
#endif

static float max_diff(const wtw_targets *a, const wtw_targets *b) {
    const float *x = (const float *)a, *y = (const float *)b;
    float m = 0;
    for (size_t i = 0; i < sizeof(wtw_targets) / sizeof(float); i++) {
        float d = fabsf(x[i] - y[i]);
        if (!(d <= m)) m = d; /* NaN counts as a difference */
    }
    return m;
}

int main(int argc, char **argv) {
    if (argc != 2) { fprintf(stderr, "usage: replay ticks.bin\n"); return 2; }
    if (check_layout()) return 3;
    FILE *f = fopen(argv[1], "rb");
    char magic[4];
    uint32_t count = 0;
    if (!f || fread(magic, 1, 4, f) != 4 || memcmp(magic, "WTWT", 4) || fread(&count, 4, 1, f) != 1) {
        fprintf(stderr, "replay: cannot read %s\n", argv[1]);
        return 2;
    }
    /* A corrupt blob must be refused, not crash. */
    wtw_controller *c = NULL;
    uint8_t junk[64] = {'W', 'T', 'W', 'B'};
    if (wtw_create(junk, sizeof junk, NULL, &c) != WTW_ERR_BLOB || c != NULL) {
        fprintf(stderr, "replay: a junk blob was not refused\n");
        return 4;
    }
    wtw_options opts = wtw_default_options();
    wtw_status s = wtw_create(wtw_blob_start, (size_t)(wtw_blob_end - wtw_blob_start), &opts, &c);
    if (s != WTW_OK) { fprintf(stderr, "replay: wtw_create: %s\n", wtw_status_str(s)); return 5; }
#ifdef WTW_ZERO_HISTORY_H
    {
        wtw_targets first;
        if (wtw_reset(c, &first) != WTW_OK || check_zero_history(&first)) return 6;
        printf("replay (C): first targets match the numpy float64 reference through the spec's action map\n");
    }
#endif
    float worst = 0;
    int mismatches = 0, faults = 0;
    tick t;
    for (uint32_t i = 0; i < count; i++) {
        if (fread(&t, sizeof t, 1, f) != 1) { fprintf(stderr, "replay: short file\n"); return 2; }
        wtw_targets out;
        wtw_status st = t.kind == 1 ? wtw_reset(c, &out) : wtw_step(c, &t.sensors, &t.command, &out);
        float d = max_diff(&out, &t.targets);
        if (d > worst || d != d) worst = d;
        if (bit_mismatches(&out, &t.targets) || (int)st != (t.kind == 1 ? 0 : t.status)) mismatches++;
        if (st == WTW_ERR_FAULTED) faults++;
    }
    wtw_destroy(c);
    fclose(f);
    printf("replay (C): %u ticks, %d faulted, max |target - rust| = %g, ticks not bit-identical = %d, blob %zu bytes\n",
           count, faults, worst, mismatches, (size_t)(wtw_blob_end - wtw_blob_start));
    return mismatches == 0 && faults > 0 ? 0 : 1;
}
