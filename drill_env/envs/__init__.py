"""The Gymnasium layer: the environment, the native vector env, the two-agent
PettingZoo env, wrappers, rendering and the registered ids."""
