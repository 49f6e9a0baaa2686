/* What both examples share: reading a blob file into a static buffer, loading
 * it into static storage, reporting a status, printing a float's bits. */
#ifndef LOAD_MODEL_H
#define LOAD_MODEL_H

#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "microvalue.h"

static uint8_t blob[1 << 20];
static _Alignas(16) uint8_t storage[16384];

static int fail(const char *what, MvStatus status) {
  fprintf(stderr, "%s: %s (status %d)\n", what, mv_status_message(status), (int)status);
  return 1;
}

/* Loads the blob file at `path`; 0 on success, else the exit code. */
static int load_model(const char *path, const MvModel **model) {
  FILE *file = fopen(path, "rb");
  if (file == NULL) {
    perror(path);
    return 2;
  }
  size_t blob_len = fread(blob, 1, sizeof blob, file);
  fclose(file);
  if (mv_model_storage_size() > sizeof storage) {
    return fail("storage", MV_STATUS_STORAGE_TOO_SMALL);
  }
  MvStatus status = mv_model_load(blob, blob_len, storage, sizeof storage, model);
  return status == MV_STATUS_OK ? 0 : fail("loading the blob", status);
}

static unsigned bits(float value) {
  uint32_t out;
  memcpy(&out, &value, sizeof out);
  return (unsigned)out;
}

#endif
