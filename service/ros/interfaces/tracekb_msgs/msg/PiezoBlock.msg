# Piezoelectric samples of every patch of the tactile sensor (LSB), in the order of the node's
# --sensor ids: `patches` rows of equal length, row-major, at the node's --piezo-rate.
# `stamp` is the Unix time of the block's first sample (0: when it arrives).
float64 stamp
uint32 patches
float32[] samples
