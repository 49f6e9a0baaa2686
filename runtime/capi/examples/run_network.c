/* Runs one network of a model blob through the microvalue C ABI and prints its
 * output as IEEE-754 bit patterns, one hexadecimal word per line.
 *
 *   run_network BLOB NETWORK OUTPUT_INDEX OUTPUT_LEN INPUT...
 *
 * Storage and scratch are static buffers: the library allocates nothing. */
#include <stdlib.h>

#include "load_model.h"

static _Alignas(16) uint8_t scratch[1 << 16];
static float input[1024];
static float output[1024];

int main(int argc, char **argv) {
  if (argc < 5) {
    fprintf(stderr, "usage: %s BLOB NETWORK OUTPUT_INDEX OUTPUT_LEN INPUT...\n", argv[0]);
    return 2;
  }
  size_t output_index = strtoul(argv[3], NULL, 10);
  size_t output_len = strtoul(argv[4], NULL, 10);
  size_t input_len = (size_t)(argc - 5);
  if (output_len > sizeof output / sizeof output[0] ||
      input_len > sizeof input / sizeof input[0]) {
    fprintf(stderr, "too many values\n");
    return 2;
  }
  for (size_t i = 0; i < input_len; i++) {
    input[i] = strtof(argv[5 + i], NULL);
  }

  const MvModel *model = NULL;
  int loaded = load_model(argv[1], &model);
  if (loaded != 0) {
    return loaded;
  }
  if (mv_model_scratch_size(model) > sizeof scratch) {
    return fail("scratch", MV_STATUS_SCRATCH_TOO_SMALL);
  }
  MvStatus status = mv_network_run(model, argv[2], input, input_len, scratch, sizeof scratch,
                          output_index, output, output_len);
  if (status != MV_STATUS_OK) {
    return fail("running the network", status);
  }
  for (size_t i = 0; i < output_len; i++) {
    printf("%08x\n", bits(output[i]));
  }
  return 0;
}
