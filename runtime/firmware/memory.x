/* qemu mps2-an386: 4 MiB of code memory at 0x0, 4 MiB of SRAM at 0x2000_0000.
   The code memory is split: the firmware links into FLASH, and BLOB is the model blob's
   partition, written apart from the firmware (qemu's generic loader, a flash partition on a
   board), so one firmware build serves every blob. Nothing is linked into BLOB; src/blob.rs
   reads it through the two symbols below, and the host loads blobs at ORIGIN(BLOB)
   (sim-host/cli/src/pil/firmware.rs). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 3M
  BLOB  : ORIGIN = 0x00300000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

__blob_start = ORIGIN(BLOB);
__blob_end = ORIGIN(BLOB) + LENGTH(BLOB);
