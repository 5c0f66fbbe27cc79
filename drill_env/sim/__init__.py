"""The physics of the main rig: parameters, the bit-rock law, the bottom-hole
profile, the dynamics kernel, metrics and the simulator (no Gymnasium)."""
