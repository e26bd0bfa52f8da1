; sfs-cam job golden
; material stainless-0.5, machine grblhal-fibre
G21 G90 G17
M5 S0
G0 X0 Y0
M4 S0
M8
; contour 0 perforate A
G0 X12 Y15 S0
G1 X13 Y15 S850 F1500
G1 X14 Y15 S0
G1 X15 Y15 S850
; contour 1 outline A
G0 X10 Y10 S0
G1 X20 Y10 S850
G1 X20 Y20 S850
G1 X10 Y20 S850
G1 X10 Y10 S850
M9
M5 S0
G0 X0 Y0
M2
