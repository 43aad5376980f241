/* QEMU's mps2-an500 (Cortex-M7): 4 MiB of SSRAM at 0 holds the image
   (loaded there as if it were flash). Of its data RAM at 0x20000000 the
   image uses only the first 128 KiB, as a part with that much RAM would:
   the statics (the executive, the mock devices, the vehicle stand-in,
   built in place) at the bottom, the stack from the top down.
   hal/tests/firmware_trace.rs asserts that the statics plus the stack's
   measured high-water mark over the whole run (set-up, ticks and the
   replanner's slices) fit with 4 KiB to spare (docs/target.md, "What
   fits"). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
