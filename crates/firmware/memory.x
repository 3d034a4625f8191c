/* The mps2-an386 board as qemu emulates it: 4 MiB of code memory at 0, 4 MiB of data RAM at
   0x2000_0000. The sensor's real budget (flash <= 64 KiB, RAM <= 16 KiB) is far smaller and is
   checked from the measured figures by .ci/firmware-check.sh rather than here, so that an image
   over budget still runs and reports how far over it is. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
