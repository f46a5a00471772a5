/* The peer of firmware/src/peer.rs: one call of CMSIS-NN's arm_fully_connected_per_channel_s8
 * (ARM-software/CMSIS-NN, Apache-2.0, built from the caller's checkout by build.rs) with its
 * structs filled from plain arguments, so that the Rust side declares one function. */
#include "arm_nnfunctions.h"

int32_t phaserl_peer_fc(const int8_t *input, int32_t inputs, const int8_t *weights,
                        const int32_t *bias, const int32_t *multiplier, const int32_t *shift,
                        int32_t outputs, int32_t input_offset, int32_t output_offset,
                        int32_t activation_min, int32_t activation_max, int8_t *output)
{
    cmsis_nn_context ctx = {.buf = 0, .size = 0};
    cmsis_nn_fc_params fc = {.input_offset = input_offset,
                             .filter_offset = 0,
                             .output_offset = output_offset,
                             .activation = {.min = activation_min, .max = activation_max}};
    cmsis_nn_per_channel_quant_params quant = {.multiplier = (int32_t *)multiplier,
                                               .shift = (int32_t *)shift};
    cmsis_nn_dims input_dims = {.n = 1, .h = 1, .w = 1, .c = inputs};
    cmsis_nn_dims filter_dims = {.n = inputs, .h = 1, .w = 1, .c = outputs};
    cmsis_nn_dims bias_dims = {.n = 1, .h = 1, .w = 1, .c = outputs};
    cmsis_nn_dims output_dims = {.n = 1, .h = 1, .w = 1, .c = outputs};
    return arm_fully_connected_per_channel_s8(&ctx, &fc, &quant, &input_dims, input, &filter_dims,
                                              weights, &bias_dims, bias, &output_dims, output);
}
