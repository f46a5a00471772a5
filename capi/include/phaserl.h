/*
 * phaserl.h: run an exported phaserl policy from C, with no heap.
 *
 * The policy bytes stay where they are (flash, a static array) and must outlive the handle.
 * phaserl_memory_size() says how many bytes of caller memory a policy needs; phaserl_load()
 * places the handle, the activation buffers and the recurrent state in that memory, which
 * must not be moved or freed while the handle is used. No function allocates or panics;
 * every one returns a status (PHASERL_OK = 0) that phaserl_status_name() names.
 * Not thread-safe per handle: one handle, one caller at a time.
 */
#ifndef PHASERL_H
#define PHASERL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum phaserl_status {
    PHASERL_OK = 0,
    PHASERL_NULL_ARGUMENT = 1,       /* a required pointer is NULL */
    PHASERL_MEMORY_TOO_SMALL = 2,    /* less memory than phaserl_memory_size() */
    PHASERL_BUFFER_TOO_SMALL = 3,    /* an output or action buffer is too short */
    PHASERL_FILE_TRUNCATED = 4,      /* the policy bytes end early */
    PHASERL_FILE_BAD_MAGIC = 5,      /* not a phaserl policy file */
    PHASERL_FILE_VERSION = 6,        /* a format version this runtime does not read */
    PHASERL_FILE_CHECKSUM = 7,       /* the CRC-32 does not match: corrupted */
    PHASERL_FILE_INVALID = 8,        /* header, shapes or values are invalid */
    PHASERL_NON_FINITE_PHASE = 9,
    PHASERL_NON_FINITE_OBSERVATION = 10,
    PHASERL_OBSERVATION_LENGTH = 11, /* obs_len differs from the policy's */
    PHASERL_NON_FINITE_OUTPUT = 12,
    PHASERL_LOG_INVALID = 13,        /* not an episode log, or its widths differ */
    PHASERL_LOG_OTHER_POLICY = 14,   /* the log was recorded with another policy file */
    PHASERL_REPLAY_MISMATCH = 15,    /* a step's outputs or action differ from the log */
    PHASERL_NO_ESTIMATOR = 16,       /* the policy carries no phase estimator */
    PHASERL_RECURRENT = 17,          /* a recurrent policy, where phaserl_act_many needs a feed-forward one */
    PHASERL_OTHER = 99
} phaserl_status;

/* A loaded policy; it lives inside the memory given to phaserl_load(). */
typedef struct phaserl_policy phaserl_policy;

/* Bytes of memory phaserl_load() needs for this policy (0 and *status set if the bytes are
 * not a valid policy). Includes alignment slack, so any address works. */
size_t phaserl_memory_size(const uint8_t *policy, size_t policy_len, phaserl_status *status);

/* Checks and loads `policy` into `memory`; *out points into `memory` on success. The
 * recurrent state starts at zero. */
phaserl_status phaserl_load(const uint8_t *policy, size_t policy_len, void *memory,
                            size_t memory_len, phaserl_policy **out);

size_t phaserl_observation_dim(const phaserl_policy *p);
size_t phaserl_output_dim(const phaserl_policy *p);
/* 1 for a discrete (Q) policy, 0 for a continuous actor. */
int phaserl_is_discrete(const phaserl_policy *p);

/* One step: the network's outputs (Q-values, or actor outputs in [-1, 1]) into `outputs`
 * (at least phaserl_output_dim() floats, or NULL), and the action: its index into *action_index
 * for a Q policy, its values into `action` (phaserl_output_dim() floats) for an actor.
 * A recurrent policy carries its state to the next call. */
phaserl_status phaserl_act(phaserl_policy *p, const float *obs, size_t obs_len, float phase,
                           float *outputs, size_t outputs_len, uint32_t *action_index,
                           float *action, size_t action_len);

/* Floats of scratch memory phaserl_act_many() needs for this policy (0 for NULL). */
size_t phaserl_batch_scratch_len(const phaserl_policy *p);

/* Many decisions of a feed-forward policy at once: `rows` observations in `obs` (row after row,
 * phaserl_observation_dim() floats each, obs_len in all) at phases[0..rows]. Row r's outputs go
 * to outputs + r * phaserl_output_dim() (or NULL), its action to action_index[r] (a Q policy;
 * or NULL) or to action + r * phaserl_output_dim() (an actor). Every row gets exactly
 * phaserl_act()'s bits; a wide network runs several times faster, 16 rows a pass sharing each
 * weight. `scratch` holds phaserl_batch_scratch_len() floats. Only reads the handle: threads
 * may share one handle, each with its own scratch. On an error, *rows_done (if not NULL) says
 * how many rows were written before the first bad one, whose status is returned; a recurrent
 * policy gets PHASERL_RECURRENT, and short buffers are refused before any row runs. */
phaserl_status phaserl_act_many(const phaserl_policy *p, float *scratch, size_t scratch_len,
                                const float *obs, size_t obs_len, const float *phases,
                                size_t rows, float *outputs, size_t outputs_len,
                                uint32_t *action_index, float *action, size_t action_len,
                                size_t *rows_done);

/* For a policy that computes its phase itself (a self-generated phase, as on Hopper): the
 * estimator's phase for this observation into *phase, remembered for the next call. Call it
 * once per step, before phaserl_act with that phase. PHASERL_NO_ESTIMATOR otherwise. */
phaserl_status phaserl_estimate_phase(phaserl_policy *p, const float *obs, size_t obs_len,
                                      float *phase);

/* Zeroes the recurrent state and the estimator's memory (an episode's start). */
phaserl_status phaserl_reset(phaserl_policy *p);

/* Replays an episode log (from `phaserl eval --record`) bit for bit. PHASERL_OK means every
 * step matched; PHASERL_REPLAY_MISMATCH sets *mismatch_step. *matched gets the steps that
 * matched either way. Resets the recurrent state. */
phaserl_status phaserl_replay(phaserl_policy *p, const uint8_t *log, size_t log_len,
                              size_t *matched, size_t *mismatch_step);

/* A static, NUL-terminated name for a status, e.g. "PHASERL_FILE_CHECKSUM"
 * ("PHASERL_UNKNOWN" for a value that is not a status). */
const char *phaserl_status_name(phaserl_status status);

#ifdef __cplusplus
}
#endif

#endif /* PHASERL_H */
