/* The protocol as the sketch uses it (hbma_rig.ino: hb_init, hb_rx, hb_poll), compiled as one
 * unit with external entry points so that `make firmware-check` can report its code size. */
#include "hbma_device.h"

void fw_init(hb_device *d, const hb_io *io, uint32_t boot_id, uint64_t now_us);
void fw_rx(hb_device *d, char c, uint64_t now_us);
void fw_poll(hb_device *d, uint64_t now_us);

void fw_init(hb_device *d, const hb_io *io, uint32_t boot_id, uint64_t now_us)
{
    hb_init(d, io, boot_id, now_us);
}

void fw_rx(hb_device *d, char c, uint64_t now_us) { hb_rx(d, c, now_us); }

void fw_poll(hb_device *d, uint64_t now_us) { hb_poll(d, now_us); }
