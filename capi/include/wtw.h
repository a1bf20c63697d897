/* wtw.h — C ABI of the Walk These Ways controller (wtw-core), for C and C++ programs such as
 * the Unitree-side bridge. Link libwtw_capi.a (plus -lpthread -ldl -lm) or libwtw_capi.so.
 *
 * Life cycle: wtw_create (validates and copies the weights blob; the only allocation) →
 * wtw_reset (send the returned targets at once) → wtw_step at 50 Hz → wtw_destroy.
 * No call allocates after wtw_create, none lets a Rust panic cross into C, and every error is a
 * status code. A handle is not thread-safe: call it from one thread (the control loop).
 *
 * Joint arrays are in SDK order FR, FL, RR, RL, each leg (hip, thigh, calf). Units are SI.
 * Checked against the Rust definitions at run time by wtw_abi_size (see capi/examples/c). */
#ifndef WTW_H
#define WTW_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum wtw_status {
    WTW_OK = 0,
    WTW_ERR_NULL = 1,        /* a required pointer was NULL */
    WTW_ERR_BLOB = 2,        /* the weights blob failed validation (magic, size, CRC, ...) */
    WTW_ERR_WEIGHTS = 3,     /* the blob's tensors do not fit the WTW networks */
    WTW_ERR_PANIC = 4,       /* an internal error was caught at the boundary; handle is unusable */
    WTW_ERR_FAULTED = 5      /* step ran, but the controller is in its safe state (damping) */
} wtw_status;

typedef enum wtw_fault {
    WTW_FAULT_NONE = 0,
    WTW_FAULT_NONFINITE_SENSORS = 1,
    WTW_FAULT_NONFINITE_COMMAND = 2,
    WTW_FAULT_NONFINITE_OUTPUT = 3,
    WTW_FAULT_POLICY_INPUT = 4,
    WTW_FAULT_STALE_SENSORS = 5,
    WTW_FAULT_TILT = 6
} wtw_fault;

typedef struct wtw_sensors {
    float rpy[3];          /* IMU roll, pitch, yaw [rad] */
    float quat[4];         /* w, x, y, z */
    float gyro[3];         /* body angular velocity [rad/s] */
    float accel[3];        /* body acceleration [m/s^2] */
    float q[12];           /* joint angles [rad] */
    float qd[12];          /* joint velocities [rad/s] */
    float tau_est[12];     /* estimated torques [N m] */
    float foot_force[4];   /* raw foot force, FR, FL, RR, RL */
    int64_t timestamp_us;  /* must advance with every new reading (stale-sensor check) */
} wtw_sensors;

/* The 15 WTW commands in the policy's order; out-of-range values are clamped. */
typedef struct wtw_command {
    float vx, vy, yaw_rate;           /* [m/s], [m/s], [rad/s] */
    float body_height;                /* offset from 0.30 m [m] */
    float frequency;                  /* gait frequency [Hz] */
    float phase, offset, bound;       /* gait timing θ1, θ2, θ3 (trot 0.5, 0, 0) */
    float duration;                   /* stance fraction (0.5) */
    float footswing_height;           /* [m] */
    float pitch, roll;                /* [rad] */
    float stance_width, stance_length;/* [m] */
    float aux_reward;                 /* 0 */
} wtw_command;

/* For the motor drivers: tau = kp (q_des - q) + kd (qd_des - qd) + tau_ff. */
typedef struct wtw_targets {
    float q_des[12];
    float qd_des[12];
    float kp[12];
    float kd[12];
    float tau_ff[12];
} wtw_targets;

typedef struct wtw_options {
    int32_t clock_order;         /* 0 = deploy (reference one-step lag), 1 = sim (training order) */
    int32_t history_fill;        /* 0 = zeros (reference), 1 = repeat the first frame */
    float tilt_limit;            /* |roll| or |pitch| above this latches a fault [rad] */
    int32_t stale_ticks;         /* ticks with an unchanged timestamp before a fault; 0 = off */
    int32_t reset_gait_on_reset; /* 1 = zero the gait index on reset */
} wtw_options;

typedef struct wtw_controller wtw_controller;

/* Defaults: deploy clock order, zero history, tilt 1.0 rad, stale after 3 ticks. */
wtw_options wtw_default_options(void);
/* The reference idle command: a 3 Hz trot in place. */
wtw_command wtw_idle_command(void);

/* Validates `blob` (a WTWB file holding adaptation.* and body.*) and copies it. `options` may be
 * NULL for the defaults. On success *out is a new handle. A blob marked meta.inference = 1
 * (scripts/blob-set-meta.py --inference symmetrized) runs mirror-symmetrized, two inferences
 * per step, as wtw-sim and wtw-go1 run it; a mark other than 0 or 1 is WTW_ERR_WEIGHTS. */
wtw_status wtw_create(const uint8_t *blob, size_t len, const wtw_options *options, wtw_controller **out);
/* Starts over; writes the first targets (to send at once). Clears a latched fault. */
wtw_status wtw_reset(wtw_controller *c, wtw_targets *out);
/* One 50 Hz tick. Always writes targets that are safe to send (damping when faulted). */
wtw_status wtw_step(wtw_controller *c, const wtw_sensors *sensors, const wtw_command *command, wtw_targets *out);
/* The latched fault (wtw_fault), WTW_FAULT_NONE if none. */
int32_t wtw_fault_code(const wtw_controller *c);
void wtw_destroy(wtw_controller *c);
const char *wtw_status_str(wtw_status s);

/* Layout check: 0 sensors, 1 command, 2 targets, 3 options → sizeof on the Rust side;
 * 10 + k → offsetof of sensors' k-th field (k = 0..8). Unknown → 0. */
size_t wtw_abi_size(int32_t which);

#ifdef __cplusplus
}
#endif
#endif /* WTW_H */
