# Example layout: a hypothetical 3-device HID tracker hub ("FP tracker v1", pid.codes test
# VID/PID), 48-byte input report 3. Positions: int16 millimetres; orientations: int16 Q15
# quaternions (x, y, z, w); right hand as float32 metres and int8 Q7 quaternion; byte 47 holds
# per-device tracked bits. OpenXR axes (+Y up, -Z forward).
device: { vendor_id: 0x1209, product_id: 0x7f00 }
report: { id: 3, length: 48 }
head:
  position: { offset: 1, type: i16, scale: 0.001 }
  orientation: { offset: 7, type: i16, scale: 3.0517578125e-05 }
  tracked: { offset: 47, bit: 0 }
left_hand:
  position: { offset: 15, type: i16, scale: 0.001 }
  orientation: { offset: 21, type: i16, scale: 3.0517578125e-05 }
  tracked: { offset: 47, bit: 1 }
right_hand:
  position: { offset: 29, type: f32 }
  orientation: { offset: 41, type: i8, scale: 0.0078125 }
  tracked: { offset: 47, bit: 2 }
