#ifndef HANDOFF_H
#define HANDOFF_H

/* Generated from src/capi/mod.rs by cbindgen (tests/c_api.rs); do not edit.
 * Regenerate: HANDOFF_BLESS=1 cargo test --test c_api */

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

/**
 * The version of this ABI; a target checks it against the header it was built with.
 */
#define HANDOFF_ABI_VERSION 1

/**
 * Success.
 */
#define HANDOFF_OK 0

/**
 * A null handle or pointer was passed.
 */
#define HANDOFF_ERR_NULL -1

/**
 * A preset or parameter set was refused (the message says which field); the running
 * parameters stay.
 */
#define HANDOFF_ERR_REFUSED -2

/**
 * A text did not fit the caller's buffer (it was cut, and is still NUL-terminated).
 */
#define HANDOFF_ERR_TRUNCATED -3

/**
 * An argument was out of its range (a mode, a controller kind, a ramp time).
 */
#define HANDOFF_ERR_RANGE -4

/**
 * The control law: the paper's unified scheme, or one of its baselines.
 */
#define HANDOFF_KIND_PROPOSED 0

/**
 * The variable admittance controller baseline.
 */
#define HANDOFF_KIND_VAC 1

/**
 * The switched force/position baseline.
 */
#define HANDOFF_KIND_FORCE_POSITION 2

/**
 * Augmentation mode: the operator's force drives the robot.
 */
#define HANDOFF_MODE_AUGMENTATION 0

/**
 * Autonomous mode: the robot holds position and contact force.
 */
#define HANDOFF_MODE_AUTONOMOUS 1

/**
 * A controller on the target: the loop, a gain ramp in progress, and what it was created from
 * (the Rust `TargetController` of src/host/target.rs, which the stand-in machine runs too).
 */
typedef struct HandoffController HandoffController;

/**
 * One sample of what the machine measures (all forces act ON the end effector, base frame,
 * X Y Z; joint quantities at the motor shaft).
 */
typedef struct HandoffMeasurement {
  /**
   * Motor shaft angles q, rad.
   */
  double joint_position_rad[3];
  /**
   * Motor shaft speeds q̇, rad/s.
   */
  double joint_velocity_rad_per_s[3];
  /**
   * Torque the drives applied over the last sample, N·m.
   */
  double joint_torque_nm[3];
  /**
   * Wrist F/T reading F_h, N.
   */
  double human_force_n[3];
  /**
   * Level of the operator's mode switch (a rising edge toggles the mode).
   */
  bool switch_pressed;
  /**
   * Level of the payload-tare button (a rising edge starts a tare).
   */
  bool tare_pressed;
} HandoffMeasurement;

/**
 * One sample of what the controller asks of the drives.
 */
typedef struct HandoffCommand {
  /**
   * Motor torque per axis, N·m.
   */
  double joint_torque_nm[3];
  /**
   * False: put the drives in their safe state (brake or zero torque).
   */
  bool enable;
} HandoffCommand;

/**
 * What the controller reports after a sample, for the machine's HMI and for telemetry.
 */
typedef struct HandoffStatus {
  /**
   * Time of the sample, counted in samples from creation, s.
   */
  double time_s;
  /**
   * The mode the operator asked for (`HANDOFF_MODE_*`).
   */
  uint8_t target_mode;
  /**
   * True in the sample where a switch happened.
   */
  bool switched;
  /**
   * True while a gain ramp is under way.
   */
  bool ramping;
  /**
   * True while a payload tare waits for the tool to move up and down in free space.
   */
  bool payload_tare_under_way;
  /**
   * The transition factor Φ (eq. 13).
   */
  double phi;
  /**
   * 0, or the latched fault's code (as in the link's `host_fault_code`, docs/protocol.md).
   */
  uint16_t fault_code;
  /**
   * x = J q, m.
   */
  double position_m[3];
  /**
   * F̂_en, the observer's environment force estimate (eq. 4), N.
   */
  double environment_force_n[3];
  /**
   * x_d (eq. 13), m.
   */
  double desired_position_m[3];
  /**
   * F_d (eq. 13), N.
   */
  double desired_force_n[3];
  /**
   * The payload the latest tare found, kg.
   */
  double payload_estimate_kg;
} HandoffStatus;

#ifdef __cplusplus
extern "C" {
#endif // __cplusplus

/**
 * The ABI version this library implements (`HANDOFF_ABI_VERSION` of its header).
 */
uint32_t handoff_abi_version(void);

/**
 * Creates a controller from a preset's JSON text (a file `handoff export --format json`
 * writes) and a control law (`HANDOFF_KIND_*`). Returns null when refused, with the reason in
 * `error` (which may be null). Allocates: call it before the control cycle starts.
 *
 * # Safety
 * `preset_json` is null or NUL-terminated; `error` is null or valid for `error_capacity` bytes.
 */
struct HandoffController *handoff_controller_create(const char *preset_json,
                                                    uint32_t kind,
                                                    char *error,
                                                    size_t error_capacity);

/**
 * Frees a controller (null is ignored).
 *
 * # Safety
 * `controller` is null or came from [`handoff_controller_create`] and is not used afterwards.
 */
void handoff_controller_destroy(struct HandoffController *controller);

/**
 * One control sample: the measurement in, the command out (and the status, if `status` is not
 * null). Call it once per sample period. No allocation, no lock, no I/O, bounded time.
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`]; the other pointers are null or valid.
 */
int32_t handoff_controller_step(struct HandoffController *controller,
                                const struct HandoffMeasurement *measurement,
                                struct HandoffCommand *command,
                                struct HandoffStatus *status);

/**
 * Changes the parameters to a preset's JSON, reached over `ramp_s` seconds of samples (0: at
 * the next sample), through the same ramp as Handoff's window. A refused set leaves the
 * running one and says why in `error`. Allocates: call it between samples, not inside one.
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`]; `preset_json` is null or
 * NUL-terminated; `error` is null or valid for `error_capacity` bytes.
 */
int32_t handoff_controller_set_params(struct HandoffController *controller,
                                      const char *preset_json,
                                      double ramp_s,
                                      char *error,
                                      size_t error_capacity);

/**
 * Asks for a mode (`HANDOFF_MODE_*`), as the window's switch does; the transition follows.
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`].
 */
int32_t handoff_controller_request_mode(struct HandoffController *controller, uint8_t mode);

/**
 * Starts a payload tare (the operator then lifts the tool and lowers it in free space).
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`].
 */
int32_t handoff_controller_tare(struct HandoffController *controller);

/**
 * Latches a fault stop (the machine's emergency stop): the command goes to the safe state.
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`].
 */
int32_t handoff_controller_emergency_stop(struct HandoffController *controller);

/**
 * Clears a fault stop; the controller restarts in AgM from the next measurement.
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`].
 */
int32_t handoff_controller_reset_fault(struct HandoffController *controller);

/**
 * The latched fault in words ("commanded torque Z: …"), or an empty text when there is none.
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`]; `buffer` is valid for `capacity` bytes.
 */
int32_t handoff_controller_fault_text(const struct HandoffController *controller,
                                      char *buffer,
                                      size_t capacity);

/**
 * The name of the preset the controller runs (the latest accepted one).
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`]; `buffer` is valid for `capacity` bytes.
 */
int32_t handoff_controller_preset_name(const struct HandoffController *controller,
                                       char *buffer,
                                       size_t capacity);

/**
 * The SHA-256 (64 hex digits) of the preset the controller runs, as `handoff export` prints
 * it: needs a buffer of 65 bytes.
 *
 * # Safety
 * `controller` came from [`handoff_controller_create`]; `buffer` is valid for `capacity` bytes.
 */
int32_t handoff_controller_preset_checksum(const struct HandoffController *controller,
                                           char *buffer,
                                           size_t capacity);

#ifdef __cplusplus
}  // extern "C"
#endif  // __cplusplus

#endif  /* HANDOFF_H */
