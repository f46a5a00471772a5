/*
 * What a firmware engineer writes first: load a policy from a byte buffer into static
 * memory, act on a few steps, and replay a recorded episode log. Built and run by
 * tests/c_api.rs:
 *
 *   cc -std=c99 -Wall -Wextra -Werror -I capi/include examples/c/main.c \
 *      target/capi/release/libphaserl_capi.a -o c_example
 *   ./c_example POLICY.phrl [LOG]
 *
 * Prints one line per step: the action, then every output as its f32 bit pattern in hex,
 * so the Rust side can compare bit for bit. Exits 0 only when everything worked and, given
 * a LOG, it replayed bit for bit. (Reading the file uses stdio only because this example runs
 * on a workstation; on a device the bytes sit in flash.)
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "phaserl.h"

/* Room for a Hopper-sized f32 phase actor (2 MB); a larger file is refused by name. */
#define MAX_FILE (4 << 20)
#define STEPS 40

static uint8_t policy_bytes[MAX_FILE];
static uint8_t log_bytes[MAX_FILE];
/* The runtime's RAM: the handle, two activation buffers and the recurrent state. */
static uint8_t memory[1 << 16];
/* The steps again, for phaserl_act_many: inputs, and what phaserl_act gave. */
static float all_obs[STEPS * 64], all_phase[STEPS], all_out[STEPS * 64], all_action[STEPS * 64];
static uint32_t all_index[STEPS];
static float batch_out[STEPS * 64], batch_action[STEPS * 64], scratch[1 << 15];
static uint32_t batch_index[STEPS];

/* Reads the whole file into buf; 0 on success, 1 (after saying why) when it cannot be read
 * or does not fit. */
static int read_file(const char *path, uint8_t *buf, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        return 1;
    }
    size_t n = fread(buf, 1, MAX_FILE, f);
    int more = fgetc(f) != EOF, bad = ferror(f);
    fclose(f);
    if (bad) {
        fprintf(stderr, "%s: read error\n", path);
        return 1;
    }
    if (more) {
        fprintf(stderr, "%s: larger than this example's %d-byte buffer\n", path, MAX_FILE);
        return 1;
    }
    *len = n;
    return 0;
}

static int fail(const char *what, phaserl_status s) {
    fprintf(stderr, "%s: %s\n", what, phaserl_status_name(s));
    return 1;
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s POLICY.phrl [LOG]\n", argv[0]);
        return 2;
    }
    size_t len = 0;
    if (read_file(argv[1], policy_bytes, &len)) return 1;
    phaserl_status s;
    size_t need = phaserl_memory_size(policy_bytes, len, &s);
    if (s != PHASERL_OK) return fail("memory_size", s);
    if (need > sizeof memory) return fail("memory", PHASERL_MEMORY_TOO_SMALL);
    phaserl_policy *p = NULL;
    s = phaserl_load(policy_bytes, len, memory, sizeof memory, &p);
    if (s != PHASERL_OK) return fail("load", s);
    printf("memory %zu\n", need);

    size_t n_obs = phaserl_observation_dim(p), n_out = phaserl_output_dim(p);
    float obs[64], out[64], action[64];
    if (n_obs > 64 || n_out > 64) return fail("dims", PHASERL_BUFFER_TOO_SMALL);
    phaserl_status refused = PHASERL_OK;
    for (int t = 0; t < STEPS; t++) {
        /* Inputs exact in binary floating point, so C and Rust compute the same ones. */
        for (size_t i = 0; i < n_obs; i++) obs[i] = (float)((t * 7 + (int)i * 3) % 11) / 4.0f - 1.0f;
        /* The phase: the policy's own estimator if it carries one, else an exact ramp. */
        float phase = (float)t * 0.375f - 3.0f;
        s = phaserl_estimate_phase(p, obs, n_obs, &phase);
        if (s != PHASERL_OK && s != PHASERL_NO_ESTIMATOR) return fail("estimate_phase", s);
        uint32_t index = 0;
        if (t == 0) {
            /* Refused calls must leave a recurrent policy's state alone: this step's line is
             * compared with a fresh state's. */
            refused = phaserl_act(p, obs, n_obs, phase, out, n_out - 1, &index, action, n_out);
            if (!phaserl_is_discrete(p)) {
                phaserl_status null_action = phaserl_act(p, obs, n_obs, phase, out, n_out, &index, NULL, n_out);
                if (null_action != PHASERL_NULL_ARGUMENT) return fail("act without an action buffer", null_action);
            }
        }
        s = phaserl_act(p, obs, n_obs, phase, out, n_out, &index, action, n_out);
        if (s != PHASERL_OK) return fail("act", s);
        memcpy(all_obs + t * n_obs, obs, n_obs * sizeof(float));
        memcpy(all_out + t * n_out, out, n_out * sizeof(float));
        memcpy(all_action + t * n_out, action, n_out * sizeof(float));
        all_phase[t] = phase;
        all_index[t] = index;
        if (phaserl_is_discrete(p)) {
            printf("%u", index);
        } else {
            for (size_t i = 0; i < n_out; i++) {
                uint32_t bits;
                memcpy(&bits, &action[i], 4);
                printf("%s%08x", i ? "," : "", bits);
            }
        }
        for (size_t i = 0; i < n_out; i++) {
            uint32_t bits;
            memcpy(&bits, &out[i], 4);
            printf(" %08x", bits);
        }
        printf("\n");
    }
    /* The same steps in one batch: a feed-forward policy gives every row phaserl_act's bits. */
    size_t n_scratch = phaserl_batch_scratch_len(p), done = 0;
    if (n_scratch > sizeof scratch / sizeof scratch[0]) return fail("scratch", PHASERL_BUFFER_TOO_SMALL);
    s = phaserl_act_many(p, scratch, n_scratch, all_obs, STEPS * n_obs, all_phase, STEPS, batch_out,
                         STEPS * n_out, batch_index, batch_action, STEPS * n_out, &done);
    if (s == PHASERL_OK) {
        int equal = 0;
        for (int t = 0; t < STEPS; t++) {
            int same = memcmp(batch_out + t * n_out, all_out + t * n_out, n_out * sizeof(float)) == 0;
            same &= phaserl_is_discrete(p) ? batch_index[t] == all_index[t]
                                           : memcmp(batch_action + t * n_out, all_action + t * n_out,
                                                    n_out * sizeof(float)) == 0;
            equal += same;
        }
        printf("act_many: %d of %d rows equal\n", equal, STEPS);
        if (equal != STEPS) return 1;
    } else {
        printf("act_many: %s\n", phaserl_status_name(s));
    }
    s = phaserl_act_many(p, scratch, n_scratch, all_obs, STEPS * n_obs, all_phase, STEPS, batch_out,
                         STEPS * n_out - 1, batch_index, batch_action, STEPS * n_out, &done);
    printf("act_many, short outputs: %s after %zu rows\n", phaserl_status_name(s), done);
    all_obs[20 * n_obs] = 0.0f / 0.0f;
    s = phaserl_act_many(p, scratch, n_scratch, all_obs, STEPS * n_obs, all_phase, STEPS, batch_out,
                         STEPS * n_out, batch_index, batch_action, STEPS * n_out, &done);
    printf("act_many, nan in row 20: %s after %zu rows\n", phaserl_status_name(s), done);
    printf("short output buffer: %s\n", phaserl_status_name(refused));
    if (phaserl_reset(p) != PHASERL_OK) return fail("reset", PHASERL_OTHER);
    /* Bad input gives a status, never a crash. */
    obs[0] = 0.0f / 0.0f;
    s = phaserl_act(p, obs, n_obs, 0.0f, out, n_out, NULL, action, n_out);
    printf("nan observation: %s\n", phaserl_status_name(s));
    s = phaserl_act(p, obs, n_obs - 1, 0.0f, out, n_out, NULL, action, n_out);
    printf("short observation: %s\n", phaserl_status_name(s));
    policy_bytes[len / 2] ^= 1;
    s = phaserl_load(policy_bytes, len, memory, sizeof memory, &p);
    printf("corrupted policy: %s\n", phaserl_status_name(s));
    policy_bytes[len / 2] ^= 1;

    if (argc > 2) {
        s = phaserl_load(policy_bytes, len, memory, sizeof memory, &p);
        if (s != PHASERL_OK) return fail("reload", s);
        size_t log_len = 0, matched = 0, at = 0;
        if (read_file(argv[2], log_bytes, &log_len)) return 1;
        s = phaserl_replay(p, log_bytes, log_len, &matched, &at);
        printf("replay: %s, %zu steps matched\n", phaserl_status_name(s), matched);
        if (s != PHASERL_OK) return 1;
        /* A flipped bit in the last step must be caught. A log that replayed holds at least its
         * 16-byte preamble, so the byte written is inside the buffer's data. */
        log_bytes[log_len - 3] ^= 0x10;
        phaserl_status flipped = phaserl_replay(p, log_bytes, log_len, &matched, &at);
        printf("replay of a flipped log: %s at step %zu\n", phaserl_status_name(flipped), at);
        if (flipped == PHASERL_OK) return 1;
    }
    return 0;
}
