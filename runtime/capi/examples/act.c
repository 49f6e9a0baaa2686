/* Acts with the controller of a model blob through the microvalue C ABI and
 * prints the action: its index, then the bit patterns of its vector and value.
 *
 *   act BLOB SEED goal G... OBSERVATIONS...
 *   act BLOB SEED task EXPRESSION OBSERVATIONS...
 *
 * G...: the goal, as many values as the model's goal width
 * (mv_model_widths). OBSERVATIONS: the episode's last observations, oldest
 * first, the current one last (at most mv_history_length(model) of them are
 * read).
 *
 * Storage and scratch are static buffers: the library allocates nothing. */
#include <stdlib.h>

#include "load_model.h"

static _Alignas(16) uint8_t scratch[1 << 18];
static float observations[1024];

int main(int argc, char **argv) {
  if (argc < 5) {
    fprintf(stderr, "usage: %s BLOB SEED (goal G... | task EXPR) OBSERVATIONS...\n", argv[0]);
    return 2;
  }
  uint64_t seed = strtoull(argv[2], NULL, 10);

  const MvModel *model = NULL;
  int loaded = load_model(argv[1], &model);
  if (loaded != 0) {
    return loaded;
  }
  MvWidths widths = mv_model_widths(model);

  float goal[16];
  const float *goal_arg = NULL;
  const char *task = NULL;
  int next;
  if (strcmp(argv[3], "goal") == 0 && widths.goal <= sizeof goal / sizeof goal[0] &&
      (size_t)argc >= 4 + widths.goal) {
    for (size_t k = 0; k < widths.goal; k++) {
      goal[k] = strtof(argv[4 + k], NULL);
    }
    goal_arg = goal;
    next = 4 + (int)widths.goal;
  } else if (strcmp(argv[3], "task") == 0) {
    task = argv[4];
    next = 5;
  } else {
    fprintf(stderr, "expected goal and %zu values, or task EXPR\n", widths.goal);
    return 2;
  }
  size_t observations_len = (size_t)(argc - next);
  if (observations_len > sizeof observations / sizeof observations[0]) {
    fprintf(stderr, "too many observation values\n");
    return 2;
  }
  for (size_t i = 0; i < observations_len; i++) {
    observations[i] = strtof(argv[next + (int)i], NULL);
  }

  if (mv_act_scratch_size(model) > sizeof scratch) {
    return fail("scratch", MV_STATUS_SCRATCH_TOO_SMALL);
  }
  MvAction action;
  MvStatus status = mv_act(model, observations, observations_len, goal_arg, task, seed, MV_REWARD_DENSE,
                  scratch, sizeof scratch, &action);
  if (status != MV_STATUS_OK) {
    return fail("acting", status);
  }
  printf("%zu\n", action.index);
  for (size_t k = 0; k < action.vector_len; k++) {
    printf("%08x\n", bits(action.vector[k]));
  }
  printf("%08x\n", bits(action.value));
  return 0;
}
