# Plant overlay: nominal. The plant flies the mission's own vehicle, exactly the one the
# controller is configured with (the same as giving no --plant at all).
world: {}
