/* Acts with the controller of a model blob through the microvalue C ABI and
 * prints the action: its index, then the bit patterns of its vector and value.
 *
 *   act BLOB SEED goal X Y Z OBSERVATION...
 *   act BLOB SEED task EXPRESSION OBSERVATION...
 *
 * Storage and scratch are static buffers: the library allocates nothing. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "microvalue.h"

static uint8_t blob[1 << 20];
static _Alignas(16) uint8_t storage[16384];
static _Alignas(16) uint8_t scratch[1 << 18];
static float observation[256];

static int fail(const char *what, MvStatus status) {
  fprintf(stderr, "%s: %s (status %d)\n", what, mv_status_message(status), (int)status);
  return 1;
}

static uint32_t bits(float value) {
  uint32_t out;
  memcpy(&out, &value, sizeof out);
  return out;
}

int main(int argc, char **argv) {
  if (argc < 5) {
    fprintf(stderr, "usage: %s BLOB SEED (goal X Y Z | task EXPR) OBSERVATION...\n", argv[0]);
    return 2;
  }
  FILE *file = fopen(argv[1], "rb");
  if (file == NULL) {
    perror(argv[1]);
    return 2;
  }
  size_t blob_len = fread(blob, 1, sizeof blob, file);
  fclose(file);
  uint64_t seed = strtoull(argv[2], NULL, 10);

  float goal[3];
  const float *goal_arg = NULL;
  const char *task = NULL;
  int next;
  if (strcmp(argv[3], "goal") == 0 && argc >= 7) {
    for (int k = 0; k < 3; k++) {
      goal[k] = strtof(argv[4 + k], NULL);
    }
    goal_arg = goal;
    next = 7;
  } else if (strcmp(argv[3], "task") == 0) {
    task = argv[4];
    next = 5;
  } else {
    fprintf(stderr, "expected goal X Y Z or task EXPR\n");
    return 2;
  }
  size_t observation_len = (size_t)(argc - next);
  if (observation_len > sizeof observation / sizeof observation[0]) {
    fprintf(stderr, "observation too long\n");
    return 2;
  }
  for (size_t i = 0; i < observation_len; i++) {
    observation[i] = strtof(argv[next + (int)i], NULL);
  }

  if (mv_model_storage_size() > sizeof storage) {
    return fail("storage", MV_STATUS_STORAGE_TOO_SMALL);
  }
  const MvModel *model = NULL;
  MvStatus status = mv_model_load(blob, blob_len, storage, sizeof storage, &model);
  if (status != MV_STATUS_OK) {
    return fail("loading the blob", status);
  }
  if (mv_act_scratch_size(model) > sizeof scratch) {
    return fail("scratch", MV_STATUS_SCRATCH_TOO_SMALL);
  }
  MvAction action;
  status = mv_act(model, observation, observation_len, goal_arg, task, seed, MV_REWARD_DENSE,
                  scratch, sizeof scratch, &action);
  if (status != MV_STATUS_OK) {
    return fail("acting", status);
  }
  printf("%zu\n%08x\n%08x\n%08x\n%08x\n", action.index, (unsigned)bits(action.vector[0]),
         (unsigned)bits(action.vector[1]), (unsigned)bits(action.vector[2]),
         (unsigned)bits(action.value));
  return 0;
}
