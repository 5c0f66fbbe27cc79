"""The rig's control task over ``N`` rows: actions, observations, reward and
episodes of the main rig, and its sensing presets (no Gymnasium)."""
